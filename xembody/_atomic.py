"""Atomic file writes and inter-process file locks, shared by every stage that writes files.

``atomic_write_text`` / ``atomic_write_bytes`` write to a temporary file in the destination's
directory, flush and ``fsync`` it, then ``os.replace`` it over the destination and ``fsync`` the
directory: a reader sees either the old file or the new one, never a partial write, even if the
writer is killed. A new file gets the mode ``0o666 & ~umask`` (like ``open(path, "w")``); an
existing file keeps its permission bits.

``replace_directory(new, target)`` puts a finished directory in place of ``target``: where the
kernel has ``renameat2(RENAME_EXCHANGE)`` (Linux) the two are swapped in one step, so a reader
always finds a complete ``target`` (old or new), then the old tree is deleted.

``locked(path)`` holds an exclusive lock on ``<path>.lock`` (via ``filelock``) so that
read-modify-write cycles of several processes on the same file are serialized. Re-read the file
*inside* the lock, then write it atomically, and no concurrent update is lost.
"""

from __future__ import annotations

import contextlib
import glob
import io
import os
import secrets
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from xembody.errors import XEmbodyError

#: Default seconds to wait for a lock before giving up.
DEFAULT_LOCK_TIMEOUT = 60.0


def lock_path(path: str | os.PathLike[str]) -> Path:
    """The lock file that guards ``path``: ``<path>.lock`` in the same directory."""
    p = Path(path)
    return p.with_name(p.name + ".lock")


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Replace ``path`` by ``data`` atomically (temp file in the same dir + fsync + os.replace)."""
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir():
        raise XEmbodyError(f"{target}: cannot write, directory {directory} does not exist")
    try:
        mode: int | None = stat.S_IMODE(target.stat().st_mode)
    except FileNotFoundError:
        mode = None
    tmp = directory / f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as exc:
        raise XEmbodyError(f"{target}: cannot create a temporary file ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        if mode is not None:
            os.chmod(tmp, mode)
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise XEmbodyError(f"{target}: write failed ({exc.strerror})") from None
        raise
    _fsync_directory(directory)


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> None:
    """Replace ``path`` by ``text`` atomically; see :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode(encoding))


def atomic_save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 100) -> None:
    """Save a matplotlib figure to ``path`` atomically (the format from the suffix)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=dpi, format=Path(path).suffix.lstrip(".") or "png")
    atomic_write_bytes(path, buffer.getvalue())


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # exists, owned by someone else
    return True


def remove_stale_temp_files(path: str | os.PathLike[str]) -> list[Path]:
    """Delete the temporary files that killed writers of ``path`` left behind; return them.

    Only ``.<name>.<pid>.<hex>.tmp`` files (the names :func:`atomic_write_bytes` uses) whose
    process no longer exists are removed. Call it while holding :func:`locked` on ``path``.
    """
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    removed: list[Path] = []
    prefix = f".{target.name}."
    for tmp in directory.glob(f".{glob.escape(target.name)}.*.tmp"):
        middle = tmp.name[len(prefix) : -len(".tmp")].split(".")
        if len(middle) != 2 or not middle[0].isdigit() or _pid_alive(int(middle[0])):
            continue
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
            removed.append(tmp)
    return removed


_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically with ``renameat2(RENAME_EXCHANGE)``; False where unsupported."""
    import ctypes
    import errno

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [
        ctypes.c_int,
        ctypes.c_char_p,
        ctypes.c_int,
        ctypes.c_char_p,
        ctypes.c_uint,
    ]
    result = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if result == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False  # no RENAME_EXCHANGE on this kernel or file system
    raise XEmbodyError(f"{b}: cannot swap in {a} ({os.strerror(code)})")


def replace_directory(new: str | os.PathLike[str], target: str | os.PathLike[str]) -> None:
    """Put the directory ``new`` at ``target`` (same file system), replacing what is there.

    With ``renameat2(RENAME_EXCHANGE)`` the swap is one atomic step and the old tree is removed
    afterwards; elsewhere the old tree is renamed aside first (a reader may then miss ``target``
    between the two renames, but never sees a partial tree). ``new`` no longer exists afterwards.
    """
    import shutil

    src, dst = Path(new), Path(target)
    if not src.is_dir():
        raise XEmbodyError(f"{src}: expected a directory to put in place of {dst}")
    if not dst.exists():
        os.replace(src, dst)
    elif _exchange(src, dst):
        shutil.rmtree(src)  # ``src`` now holds the old tree
    else:
        aside = dst.with_name(f".{dst.name}.old-{os.getpid()}.{secrets.token_hex(4)}")
        os.replace(dst, aside)
        os.replace(src, dst)
        shutil.rmtree(aside, ignore_errors=True)
    _fsync_directory(dst.parent if str(dst.parent) else Path("."))


def _fsync_directory(directory: Path) -> None:
    """Make the rename durable (best effort: some filesystems cannot open a directory)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def scratch_directory(path: str | os.PathLike[str]) -> Iterator[Path]:
    """``path`` as the name of a scratch directory for the block: whatever stands there is removed
    first, and what the block leaves there is removed when it ends (on an error too). The block
    creates the directory (or moves it away, e.g. with :func:`replace_directory`)."""
    import shutil

    scratch = Path(path)
    shutil.rmtree(scratch, ignore_errors=True)
    try:
        yield scratch
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


@contextlib.contextmanager
def locked(
    path: str | os.PathLike[str], *, timeout: float = DEFAULT_LOCK_TIMEOUT
) -> Iterator[Path]:
    """Hold an exclusive inter-process lock on ``<path>.lock`` for the duration of the block.

    Yields the lock file's path. Raises :class:`~xembody.errors.XEmbodyError` when the lock is not
    acquired within ``timeout`` seconds. The lock file stays on disk (removing it would race).
    """
    import filelock

    lock_file = lock_path(path)
    if not lock_file.parent.is_dir():
        raise XEmbodyError(f"{path}: cannot lock, directory {lock_file.parent} does not exist")
    lock = filelock.FileLock(str(lock_file), timeout=timeout)
    try:
        lock.acquire()
    except filelock.Timeout:
        raise XEmbodyError(
            f"{path}: could not acquire the lock {lock_file} within {timeout:g} s "
            "(is another xembody process writing this file?)"
        ) from None
    try:
        yield lock_file
    finally:
        lock.release()


__all__ = [
    "DEFAULT_LOCK_TIMEOUT",
    "atomic_write_bytes",
    "atomic_write_text",
    "lock_path",
    "locked",
    "remove_stale_temp_files",
    "replace_directory",
    "scratch_directory",
]
