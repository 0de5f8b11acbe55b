"""``xembody ingest``: user recordings of a registered robot -> native xembody recordings.

:func:`ingest` reads a source (:data:`FORMATS`: ``robomimic``, ``hdf5``, ``npz``, ``lerobot``),
turns every episode into a native :class:`~xembody.collect.recording.Episode` of the robot
(:func:`xembody.interchange.convert.to_native`: joints matched by name, resampled to the robot's
control rate, missing fields filled) and writes ``<out>/<robot>/<task>/session_<k>.h5`` with
:class:`~xembody.collect.recording.RecordingWriter`, the layout ``xembody build`` reads. All files
of one call are written atomically together: any error leaves no new file behind.

Sessions (the unit of the train/val/test split): ``session`` if given (with
``episodes_per_session``, consecutive sessions ``session, session + 1, ...``), else the session a
LeRobot export of xdemo recorded, else the next free session number of ``<robot>/<task>``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from xembody.collect.recording import RecordingWriter, recording_path
from xembody.errors import RecordingError, UsageError, closest
from xembody.interchange.source import SourceEpisode
from xembody.robots.config import RobotConfig

FORMATS: tuple[str, ...] = ("robomimic", "hdf5", "npz", "lerobot")
_SUFFIXES = {"robomimic": (".hdf5", ".h5"), "hdf5": (".hdf5", ".h5"), "npz": (".npz",)}
_TASK_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class IngestSummary:
    """What :func:`ingest` wrote: the files and, per file, the number of episodes and steps."""

    robot: str
    files: tuple[tuple[Path, int, int], ...]
    resampled: int

    @property
    def num_episodes(self) -> int:
        return sum(n for _, n, _ in self.files)

    @property
    def num_steps(self) -> int:
        return sum(s for _, _, s in self.files)

    def lines(self) -> list[str]:
        out = [
            f"ingested {self.num_episodes} episodes ({self.num_steps} steps) of {self.robot!r}"
            + (f", {self.resampled} resampled to the control rate" if self.resampled else "")
        ]
        out += [f"  {path}  {n} episodes, {s} steps" for path, n, s in self.files]
        return out


def _inputs(fmt: str, path: Path) -> list[Path]:
    if not path.exists():
        raise UsageError(f"--input: {path} not found")
    if fmt == "lerobot" or path.is_file():
        return [path]
    found = sorted(p for p in path.iterdir() if p.suffix.lower() in _SUFFIXES[fmt])
    if not found:
        raise UsageError(
            f"--input: no {'/'.join(_SUFFIXES[fmt])} files in directory {path} for format {fmt!r}"
        )
    return found


def read_source(
    fmt: str, path: str | os.PathLike[str], config: RobotConfig, *, flip_images: bool | None = None
) -> Iterator[SourceEpisode]:
    """Episodes of one input (file or directory) in format ``fmt``, in source order."""
    if fmt not in FORMATS:
        raise UsageError(
            f"--format: expected one of {', '.join(FORMATS)}, found {fmt!r}{closest(fmt, FORMATS)}"
        )
    for item in _inputs(fmt, Path(path)):
        if fmt == "robomimic":
            from xembody.interchange.ingest.robomimic import read_robomimic

            yield from read_robomimic(
                item, flip_images=True if flip_images is None else flip_images
            )
            continue
        if fmt == "lerobot":
            from xembody.interchange.ingest.lerobot import read_lerobot

            episodes: Iterator[SourceEpisode] = read_lerobot(item, config)
        elif fmt == "hdf5":
            from xembody.interchange.ingest.plain import read_plain_hdf5

            episodes = read_plain_hdf5(item)
        else:
            from xembody.interchange.ingest.plain import read_npz

            episodes = read_npz(item)
        for episode in episodes:
            if flip_images:
                episode = _flipped(episode)
            yield episode


def _flipped(episode: SourceEpisode) -> SourceEpisode:
    from dataclasses import replace

    return replace(episode, images={k: v[:, ::-1] for k, v in episode.images.items()})


def _next_session(out: Path, robot: str, task: str) -> int:
    folder = out / robot / task
    used = [int(m.group(1)) for p in folder.glob("session_*.h5")
            if (m := re.match(r"^session_(\d+)\.h5$", p.name))]  # fmt: skip
    return max(used) + 1 if used else 0


def default_instruction(task: str) -> str:
    """The canonical instruction of a known simulated task, else the task name in words."""
    from xembody.envs.tasks import TASKS

    for name, spec in TASKS.items():
        if name.lower() == task.lower():
            return spec.instruction
    return task.replace("_", " ")


def ingest(
    robot: str,
    fmt: str,
    input_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    task: str | None = None,
    instruction: str | None = None,
    fps: float | None = None,
    session: int | None = None,
    episodes_per_session: int | None = None,
    registry: str | os.PathLike[str] | None = None,
    flip_images: bool | None = None,
    overwrite: bool = False,
) -> IngestSummary:
    """Convert the recordings at ``input_path`` into native recordings under ``out``.

    See the module docstring for sessions and :mod:`xembody.interchange.convert` for the field
    rules. Raises :class:`~xembody.errors.RecordingError` / ``UsageError`` / ``DatasetError``
    naming the file, the episode and the field; nothing is written then.
    """
    from xembody.interchange.convert import on_grid, source_times, to_native
    from xembody.robots.registry import load_registry

    config = load_registry(registry)[robot]
    if task is not None and not _TASK_PATTERN.match(task):
        raise UsageError(
            f"--task: expected a name of letters, digits, '_', '-' or '.', found {task!r}"
        )
    if session is not None and (isinstance(session, bool) or int(session) < 0):
        raise UsageError(f"--session: expected an integer >= 0, found {session!r}")
    if episodes_per_session is not None and int(episodes_per_session) < 1:
        raise UsageError(
            f"--episodes-per-session: expected an integer >= 1, found {episodes_per_session!r}"
        )
    out_dir = Path(out)
    writers: dict[tuple[str, int], RecordingWriter] = {}
    counts: dict[tuple[str, int], list[int]] = {}
    next_free: dict[str, int] = {}
    seen_per_task: dict[str, int] = {}
    resampled = 0
    try:
        for source in read_source(fmt, input_path, config, flip_images=flip_images):
            name = task or source.task
            if not name:
                raise UsageError(
                    f"{source.where}: the recording does not name its task; pass --task NAME"
                )
            if not _TASK_PATTERN.match(name):
                raise RecordingError(f"{source.where}, field 'task': not a usable name {name!r}")
            k = seen_per_task.get(name, 0)
            seen_per_task[name] = k + 1
            if session is not None:
                number = int(session) + (
                    k // int(episodes_per_session) if episodes_per_session else 0
                )
                episode_id = None
            elif source.session is not None:
                number, episode_id = source.session, source.episode_id
            else:
                if name not in next_free:
                    next_free[name] = _next_session(out_dir, config.name, name)
                number = next_free[name] + (
                    k // int(episodes_per_session) if episodes_per_session else 0
                )
                episode_id = None
            key = (name, number)
            if key not in writers:
                path = recording_path(out_dir, config.name, name, number)
                writer = RecordingWriter(
                    path, robot=config.name, task=name, session=number, overwrite=overwrite
                )
                writer.open()
                writers[key] = writer
                counts[key] = [0, 0]
            if episode_id is None:
                episode_id = counts[key][0]
            native = to_native(
                config,
                source,
                task=name,
                session=number,
                episode_id=int(episode_id),
                instruction=instruction or source.instruction or default_instruction(name),
                fps=fps,
                expert=f"ingest:{fmt}",
            )
            resampled += not on_grid(source_times(source, fps), config.control_hz)
            writers[key].append(native)
            counts[key][0] += 1
            counts[key][1] += native.num_steps
        if not writers:
            raise RecordingError(f"{input_path}: no episodes of robot {config.name!r} found")
    except BaseException:
        for writer in writers.values():
            writer.abort()
        raise
    for writer in writers.values():
        writer.close()
    files = tuple((writers[key].path, counts[key][0], counts[key][1]) for key in sorted(writers))
    return IngestSummary(robot=config.name, files=files, resampled=resampled)


__all__ = ["FORMATS", "IngestSummary", "default_instruction", "ingest", "read_source"]
