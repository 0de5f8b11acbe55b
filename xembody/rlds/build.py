"""Build ``xdemo`` configs into a TFDS data dir without ever breaking the previous version.

Each config is prepared into a private temporary data dir (``<data_dir>/.xdemo-build-*``, same
file system) and only after TFDS finished and the side files were written is its version directory
swapped in: the old ``xdemo/<config>/<version>`` is renamed aside, the new one renamed into place, the
old one deleted. A build that fails or is interrupted removes its temporary dir and leaves the old
version untouched; a crash between the two renames is repaired by the next build (the aside copy
is put back). Before anything is written, every recording the configs use is read and checked
(:func:`check_recordings`): by default a bad one is an error, so nothing is written at all. The
data dir is the standard TFDS one (``$TFDS_DATA_DIR`` or
``~/tensorflow_datasets``), so ``tfds.load('xdemo/<config>', data_dir=...)`` reads the result
without importing xembody.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypedDict, Unpack

from xembody.errors import DatasetError, UnknownEmbodimentError, closest
from xembody.rlds.locate import default_data_dir

DATASET_NAME = "xdemo"
TMP_PREFIX = ".xdemo-build-"
ASIDE_PREFIX = ".aside-"


@dataclass(frozen=True)
class ConfigBuildResult:
    """What one config's build wrote."""

    config: str
    version_dir: Path
    splits: dict[str, int]
    num_episodes: int
    num_steps: int
    num_quarantined: int
    num_bytes: int
    seconds: float

    @property
    def steps_per_second(self) -> float:
        return self.num_steps / self.seconds if self.seconds > 0 else 0.0


@dataclass(frozen=True)
class BuildSummary:
    """All configs of one ``xembody build``."""

    data_dir: Path
    results: tuple[ConfigBuildResult, ...]

    def table(self) -> str:
        rows = [
            ["config", "episodes", "steps", "train", "val", "test", "mini", "quarantined", "MB",
             "s", "steps/s"],
        ]  # fmt: skip
        for r in self.results:
            rows.append(
                [
                    r.config,
                    str(r.num_episodes),
                    str(r.num_steps),
                    *(str(r.splits.get(s, 0)) for s in ("train", "val", "test", "mini")),
                    str(r.num_quarantined),
                    f"{r.num_bytes / 1e6:.2f}",
                    f"{r.seconds:.1f}",
                    f"{r.steps_per_second:.0f}",
                ]
            )
        widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
        lines = ["  ".join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in
                           enumerate(zip(row, widths, strict=True))) for row in rows]  # fmt: skip
        lines.insert(1, "  ".join("-" * w for w in widths))
        return "\n".join(lines)


def resolve_configs(names: Sequence[str] | None) -> list[str]:
    """Validate config names against the registry (``None`` / ``["all"]`` -> ``["all"]``)."""
    from xembody.robots.registry import load_registry

    valid = [*load_registry(), "all"]
    chosen = list(names) if names else ["all"]
    for name in chosen:
        if name not in valid:
            raise UnknownEmbodimentError(
                f"--configs: unknown config {name!r}{closest(name, valid)}; "
                f"expected any of {', '.join(valid)}"
            )
    return list(dict.fromkeys(chosen))


def _dir_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def _repair(config_dir: Path, version: str) -> None:
    """Put back an aside copy left by a crash between the two renames of a swap."""
    final = config_dir / version
    if final.exists() or not config_dir.is_dir():
        return
    asides = sorted(config_dir.glob(f"{ASIDE_PREFIX}{version}-*"))
    if asides:
        os.rename(asides[-1], final)


def swap_in(new_version_dir: Path, final: Path) -> None:
    """Replace ``final`` by ``new_version_dir`` (two renames on one file system)."""
    final.parent.mkdir(parents=True, exist_ok=True)
    aside = final.with_name(f"{ASIDE_PREFIX}{final.name}-{secrets.token_hex(4)}")
    had_old = final.exists()
    if had_old:
        os.rename(final, aside)
    try:
        os.rename(new_version_dir, final)
    except OSError:
        if had_old:
            os.rename(aside, final)
        raise
    if had_old:
        shutil.rmtree(aside, ignore_errors=True)


class BuildFields(TypedDict, total=False):
    """The keyword arguments of :func:`build` that make :class:`BuildOptions`."""

    image_size: int | None
    beam: bool
    workers: int
    progress: bool
    beam_options: str | Sequence[str] | None
    verbose: bool


@dataclass(frozen=True)
class BuildOptions:
    """How every config of one build is built (checked on construction).

    ``image_size``: frames resized to N x N (``None``: as recorded). ``beam``: make the examples
    in an Apache Beam pipeline (``beam_options``: extra pipeline flags, see
    :func:`beam_pipeline_options`; an error without ``beam``). ``workers``: processes.
    ``progress``: one xembody bar per config. ``verbose``: keep TFDS's own messages and progress
    bars (silenced otherwise).
    """

    image_size: int | None = None
    beam: bool = False
    workers: int = 1
    progress: bool = False
    beam_options: str | Sequence[str] | None = None
    verbose: bool = False

    def __post_init__(self) -> None:
        if self.image_size is not None and int(self.image_size) < 1:
            raise DatasetError(
                f"--image-size: expected a positive integer, found {self.image_size}"
            )
        if int(self.workers) < 1:
            raise DatasetError(f"--workers: expected a positive integer, found {self.workers}")
        if self.beam_options and not self.beam:
            raise DatasetError("--beam-options: only used with --beam")


def build_config(
    config: str, raw_dir: Path, data_dir: Path, options: BuildOptions | None = None
) -> ConfigBuildResult:
    """Build one config atomically (see the module docstring); ``options`` default:
    ``BuildOptions()``."""
    import tensorflow_datasets as tfds

    from xembody._atomic import locked, scratch_directory
    from xembody._threads import worker_threads
    from xembody.rlds.xdemo import XDEMO_VERSION, Xdemo, import_beam

    options = BuildOptions() if options is None else options
    beam, workers, verbose = options.beam, options.workers, options.verbose
    if beam:
        import_beam(quiet=not verbose)
    start = time.perf_counter()
    data_dir.mkdir(parents=True, exist_ok=True)
    tmp_root = data_dir / f"{TMP_PREFIX}{config}-{os.getpid()}-{secrets.token_hex(4)}"
    with scratch_directory(tmp_root):
        builder = Xdemo(
            config=config,
            data_dir=str(tmp_root),
            raw_dir=raw_dir,
            image_size=options.image_size,
            beam=beam,
            workers=workers,
            progress=options.progress,
            quiet=not verbose,
        )
        pipeline = (
            beam_pipeline_options(workers, options.beam_options, quiet=not verbose)
            if beam
            else None
        )
        download_config = tfds.download.DownloadConfig(
            manual_dir=str(raw_dir), beam_options=pipeline
        )
        local = beam and _is_local(pipeline)
        with (
            _tfds_output(verbose),
            _workers_stderr_to_log(local and not verbose, tmp_root),
            worker_threads(workers) if local and workers > 1 else contextlib.nullcontext(),
        ):  # the local runner's worker processes: each its share of the cores
            builder.download_and_prepare(download_config=download_config)
        built = Path(str(builder.data_path))
        splits = {name: int(s.num_examples) for name, s in builder.info.splits.items()}
        plan = builder._plan
        mini = builder.views.get("mini", {}).get("split", "")
        if mini.startswith("train[:"):
            splits["mini"] = int(mini[len("train[:") : -1])  # a view (train[:k]), not a split
        num_steps = sum(e.num_steps for e in plan.episodes.values()) if plan else 0
        num_quarantined = len(plan.quarantine) if plan else 0
        num_episodes = len(plan.episodes) if plan else 0
        num_bytes = _dir_bytes(built)
        final = data_dir / DATASET_NAME / config / XDEMO_VERSION
        with locked(data_dir / f".{DATASET_NAME}-{config}"):
            _repair(final.parent, XDEMO_VERSION)
            swap_in(built, final)
    return ConfigBuildResult(
        config=config,
        version_dir=final,
        splits=splits,
        num_episodes=num_episodes,
        num_steps=num_steps,
        num_quarantined=num_quarantined,
        num_bytes=num_bytes,
        seconds=time.perf_counter() - start,
    )


def beam_pipeline_options(
    workers: int = 1, extra: str | Sequence[str] | None = None, *, quiet: bool = True
) -> Any:
    """Beam ``PipelineOptions``: ``extra`` flags (a shell-quoted string or a list) passed through.

    A flag may be written without its leading ``--`` (``"runner=FlinkRunner parallelism=8"``).
    Without ``--runner`` in ``extra``: the local DirectRunner, ``--direct_num_workers=workers``,
    multi-processing when ``workers > 1``. ``quiet`` adds
    ``--default_sdk_harness_log_level=WARNING`` (the workers' INFO chatter) unless ``extra`` sets it.
    """
    import shlex

    from apache_beam.options.pipeline_options import PipelineOptions

    tokens = shlex.split(extra) if isinstance(extra, str) else list(extra or [])
    flags = [t if t.startswith("-") else f"--{t}" for t in tokens]  # "runner=X" is "--runner=X"
    names = {f.lstrip("-").split("=", 1)[0] for f in flags}
    if "runner" not in names:
        flags = ["--runner=DirectRunner", *flags]
        if "direct_num_workers" not in names:
            flags.append(f"--direct_num_workers={max(1, workers)}")
        if workers > 1 and "direct_running_mode" not in names:
            flags.append("--direct_running_mode=multi_processing")
    if quiet and "default_sdk_harness_log_level" not in names:
        flags.append("--default_sdk_harness_log_level=WARNING")
    return PipelineOptions(flags=flags)


def _is_local(options: Any) -> bool:
    from xembody.rlds.xdemo import _is_local_runner

    return _is_local_runner(options)


@contextlib.contextmanager
def _workers_stderr_to_log(enabled: bool, tmp_root: Path) -> Iterator[None]:
    """Beam's local worker processes (which inherit file descriptor 2) log to a file.

    Their start-up notices and harness logs would bury the progress bar. ``sys.stderr`` (the bar,
    this process's own messages) keeps the terminal; on failure the log's tail is printed there.
    """
    if not enabled:
        yield
        return
    import sys

    tmp_root.mkdir(parents=True, exist_ok=True)
    log_path = tmp_root / "beam-workers.log"
    sys.stderr.flush()
    saved_fd = os.dup(2)
    saved_stderr = sys.stderr
    terminal = os.fdopen(os.dup(saved_fd), "w", buffering=1, encoding="utf-8", errors="replace")
    with open(log_path, "ab") as log:
        os.dup2(log.fileno(), 2)
    sys.stderr = terminal
    failed = False
    try:
        yield
    except BaseException:
        failed = True
        raise
    finally:
        os.dup2(saved_fd, 2)
        os.close(saved_fd)
        sys.stderr = saved_stderr
        terminal.close()
        if failed:
            tail = log_path.read_text(errors="replace").splitlines()[-20:]
            if tail:
                print("Beam worker log (last lines):", *tail, sep="\n", file=sys.stderr)


@contextlib.contextmanager
def _tfds_output(verbose: bool) -> Iterator[None]:
    """TFDS's progress bars and INFO logging off for the block unless ``verbose``."""
    if verbose:
        yield
        return
    from absl import logging as absl_logging
    from tensorflow_datasets.core.utils import tqdm_utils

    was_active = bool(getattr(tqdm_utils, "_active", True))
    level = absl_logging.get_verbosity()
    tqdm_utils.display_progress_bar(False)
    absl_logging.set_verbosity(absl_logging.WARNING)
    try:
        yield
    finally:
        tqdm_utils.display_progress_bar(was_active)
        absl_logging.set_verbosity(level)


def build(
    raw_dir: str | os.PathLike[str],
    *,
    data_dir: str | os.PathLike[str] | None = None,
    configs: Sequence[str] | None = None,
    on_bad_recording: str = "error",
    **fields: Unpack[BuildFields],
) -> BuildSummary:
    """Build ``configs`` (default ``["all"]``) from ``raw_dir`` into ``data_dir``.

    ``fields``: those of :class:`BuildOptions` (its defaults), checked before anything is read.
    Every recording is read and checked before anything is written (:func:`check_recordings`).
    ``on_bad_recording``: ``"error"`` (default) raises :class:`~xembody.errors.RecordingError`
    naming the first bad file, episode and field, and writes nothing; ``"quarantine"`` leaves bad
    episodes out and lists them in each version's ``quarantine.json``.
    """
    from xembody.rlds.plan import BAD_RECORDING_POLICIES

    if on_bad_recording not in BAD_RECORDING_POLICIES:
        raise DatasetError(
            f"--on-bad-recording: expected one of {', '.join(BAD_RECORDING_POLICIES)}, found "
            f"{on_bad_recording!r}"
        )
    raw = Path(raw_dir)
    if not raw.is_dir():
        raise DatasetError(f"--raw: recording directory {raw} not found")
    options = BuildOptions(**fields)
    target = Path(data_dir).expanduser() if data_dir else default_data_dir()
    for parent in (target, *target.parents):
        if parent.exists():
            if not parent.is_dir():
                raise DatasetError(f"--data-dir: {parent} exists and is not a directory")
            break
    names = resolve_configs(configs)
    check_recordings(
        raw,
        names,
        on_bad_recording=on_bad_recording,
        workers=options.workers,
        progress=options.progress,
    )
    results = [build_config(name, raw, target, options) for name in names]
    return BuildSummary(target, tuple(results))


def check_recordings(
    raw_dir: str | os.PathLike[str],
    configs: Sequence[str],
    *,
    on_bad_recording: str = "error",
    workers: int = 1,
    progress: bool = False,
) -> None:
    """Read and check every recording the ``configs`` use; write nothing.

    Raises :class:`~xembody.errors.RecordingError` on the first bad episode or file when
    ``on_bad_recording == "error"``, and :class:`DatasetError` for a config left without any valid
    episode. The per-file results are cached (:mod:`xembody.rlds.plan`), so the build that follows
    does not read the recordings' numbers again.
    """
    from xembody.rlds.plan import bad_recording_error, make_plan, no_episodes_error
    from xembody.robots.registry import load_registry

    registry = load_registry()
    for name in configs:
        embodiments = list(registry) if name == "all" else [name]
        plan = make_plan(
            raw_dir, {n: registry[n] for n in embodiments}, workers=workers, progress=progress
        )
        error = bad_recording_error(plan) if on_bad_recording == "error" else None
        if error is not None:
            raise error
        if not plan.splits:
            raise no_episodes_error(plan, name, raw_dir)


__all__ = [
    "DATASET_NAME",
    "BuildFields",
    "BuildOptions",
    "BuildSummary",
    "ConfigBuildResult",
    "beam_pipeline_options",
    "build",
    "build_config",
    "check_recordings",
    "default_data_dir",
    "resolve_configs",
    "swap_in",
]
