"""``xembody ingest``: user recordings of a registered robot -> native xembody recordings.

:func:`ingest` reads a source (:data:`FORMATS`: ``robomimic``, ``hdf5``, ``npz``, ``lerobot``),
turns every episode into a native :class:`~xembody.collect.recording.Episode` of the robot
(:func:`xembody.interchange.convert.to_native`: joints matched by name, resampled to the robot's
control rate, missing fields filled), runs the recording checks that ``xembody build`` runs
(:func:`xembody.collect.checks.check_episode`: joint limits, jumps, TCP reach, gripper range) and
only then writes ``<out>/<robot>/<task>/session_<k>.h5`` with
:class:`~xembody.collect.recording.RecordingWriter`, the layout ``xembody build`` reads.

It works in two passes over the input: the first reads, converts and checks every episode and
plans the files, writing nothing; the second reads the input again and writes the accepted
episodes (one episode in memory at a time). All files of one call are moved into place together
at the end.

Bad recordings (``on_bad_recording``, ``--on-bad-recording``):

- ``"error"`` (default): one bad episode or unreadable file stops ingest before anything is
  written, with a :class:`~xembody.errors.RecordingError` naming the input file, the episode
  (group or file), the field and the step, and how many more bad ones there are.
- ``"quarantine"``: the good episodes are written; the bad ones are listed with their reasons in
  ``<out>/quarantine.json`` (:data:`QUARANTINE_FILE`, written atomically; each quarantine run
  replaces it), in the entry format of ``xembody build``'s ``quarantine.json``.

Steps in the messages of the recording checks count the robot's native steps (after resampling,
when the source had another rate); errors raised while reading count the source's samples.

Sessions (the unit of the train/val/test split): ``session`` if given (with
``episodes_per_session``, consecutive sessions ``session, session + 1, ...``), else the session a
LeRobot export of xdemo recorded, else the next free session number of ``<robot>/<task>``.
Bad episodes take no episode or session number.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, TypedDict, Unpack

import numpy as np

from xembody.collect.recording import Episode, RecordingWriter, recording_path
from xembody.errors import ConfigError, RecordingError, XEmbodyError, closest
from xembody.interchange.ingest.rejected import REJECTING_ERRORS, Rejected
from xembody.interchange.source import SourceEpisode
from xembody.robots.config import RobotConfig

if TYPE_CHECKING:
    from xembody.rlds.plan import QuarantinedEpisode

FORMATS: tuple[str, ...] = ("robomimic", "hdf5", "npz", "lerobot")
#: What ingest does with a bad recording (the same choices as ``xembody build``).
BAD_RECORDING_POLICIES: tuple[str, ...] = ("error", "quarantine")
#: The list of quarantined episodes, in ``<out>``.
QUARANTINE_FILE = "quarantine.json"
_SUFFIXES = {"robomimic": (".hdf5", ".h5"), "hdf5": (".hdf5", ".h5"), "npz": (".npz",)}
_TASK_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class IngestSummary:
    """What :func:`ingest` wrote: the files and, per file, the number of episodes and steps.

    ``quarantined``: the episodes left out (``on_bad_recording="quarantine"``), listed in
    ``quarantine_file``.
    """

    robot: str
    files: tuple[tuple[Path, int, int], ...]
    resampled: int
    quarantined: tuple[QuarantinedEpisode, ...] = ()
    quarantine_file: Path | None = None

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
        if self.quarantine_file is not None:
            out.append(
                f"quarantined {len(self.quarantined)} bad episode(s) or file(s): see "
                f"{self.quarantine_file}"
            )
        return out


def _inputs(fmt: str, path: Path) -> list[Path]:
    if not path.exists():
        raise ConfigError(f"--input: {path} not found")
    if fmt == "lerobot" or path.is_file():
        return [path]
    found = sorted(p for p in path.iterdir() if p.suffix.lower() in _SUFFIXES[fmt])
    if not found:
        raise ConfigError(
            f"--input: no {'/'.join(_SUFFIXES[fmt])} files in directory {path} for format {fmt!r}"
        )
    return found


def _read_file(
    fmt: str, item: Path, config: RobotConfig, flip_images: bool | None
) -> Iterator[SourceEpisode | Rejected]:
    if fmt == "robomimic":
        from xembody.interchange.ingest.robomimic import read_robomimic

        yield from read_robomimic(item, flip_images=True if flip_images is None else flip_images)
        return
    episodes: Iterator[SourceEpisode | Rejected]
    if fmt == "lerobot":
        from xembody.interchange.ingest.lerobot import read_lerobot

        episodes = read_lerobot(item, config)
    elif fmt == "hdf5":
        from xembody.interchange.ingest.plain import read_plain_hdf5

        episodes = read_plain_hdf5(item)
    else:
        from xembody.interchange.ingest.plain import read_npz

        episodes = read_npz(item)
    for episode in episodes:
        if flip_images and isinstance(episode, SourceEpisode):
            episode = _flipped(episode)
        yield episode


def read_items(
    fmt: str, path: str | os.PathLike[str], config: RobotConfig, *, flip_images: bool | None = None
) -> Iterator[tuple[Path, SourceEpisode | Rejected]]:
    """``(input file, episode)`` of one input (file or directory) in format ``fmt``, in order.

    An episode or file that cannot be read comes as a :class:`Rejected` (a file's: ``episode``
    None); reading goes on with the next one.
    """
    if fmt not in FORMATS:
        raise ConfigError(
            f"--format: expected one of {', '.join(FORMATS)}, found {fmt!r}{closest(fmt, FORMATS)}"
        )
    for item in _inputs(fmt, Path(path)):
        try:
            for episode in _read_file(fmt, item, config, flip_images):
                yield item, episode
        except REJECTING_ERRORS as exc:
            yield item, Rejected(item, None, exc)


def read_source(
    fmt: str, path: str | os.PathLike[str], config: RobotConfig, *, flip_images: bool | None = None
) -> Iterator[SourceEpisode]:
    """Episodes of one input (file or directory) in format ``fmt``, in source order.

    Raises the error of the first episode or file that cannot be read.
    """
    for _, episode in read_items(fmt, path, config, flip_images=flip_images):
        if isinstance(episode, Rejected):
            raise episode.error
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
    from xembody.tasks import TASKS

    for name, spec in TASKS.items():
        if name.lower() == task.lower():
            return spec.instruction
    return task.replace("_", " ")


def _episode_name(file: Path, where: str) -> str | None:
    """The episode's name in its file (``data/demo_3``), from a reader's ``where``."""
    prefix = f"{file}, "
    return where[len(prefix) :] if where.startswith(prefix) else None


@dataclass(frozen=True)
class _Accepted:
    """A good episode: its place in the input stream and where it goes."""

    index: int
    task: str
    session: int
    episode_id: int
    instruction: str
    steps: int


@dataclass(frozen=True)
class _Bad:
    """A bad episode or file: the quarantine entry, its name in the file, the one-line message."""

    entry: QuarantinedEpisode
    episode: str | None
    message: str
    kind: type[XEmbodyError]


class _Item(Protocol):
    """What the first pass reads of every episode (a SourceEpisode, a CardRecord)."""

    @property
    def where(self) -> str: ...
    @property
    def task(self) -> str | None: ...
    @property
    def instruction(self) -> str | None: ...
    @property
    def session(self) -> int | None: ...
    @property
    def episode_id(self) -> int | None: ...


@dataclass(frozen=True)
class _Input:
    """One input to ingest: its ``path``, its ``(file, episode or Rejected)`` stream (read twice:
    planning, then writing), how one episode becomes a native one, and whether that resamples
    it."""

    path: str | os.PathLike[str]
    items: Callable[[], Iterator[tuple[Path, Any]]]
    convert: Callable[..., Episode]
    resampled: Callable[[RobotConfig, Any], bool]
    #: the name of the input in ``quarantine.json`` (``format``)
    label: str


@dataclass
class _Plan:
    accepted: list[_Accepted]
    bad: list[_Bad]
    resampled: int


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _plan(
    config: RobotConfig,
    source: _Input,
    out_dir: Path,
    *,
    task: str | None,
    instruction: str | None,
    session: int | None,
    episodes_per_session: int | None,
    progress: bool = False,
) -> _Plan:
    """The first pass: read, convert and check every episode; assign sessions to the good ones."""
    from xembody._progress import tracked
    from xembody.collect.checks import check_episode
    from xembody.rlds.plan import QuarantinedEpisode

    plan = _Plan([], [], 0)
    position: dict[Path, int] = {}
    next_free: dict[str, int] = {}
    seen_per_task: dict[str, int] = {}
    per_session: dict[tuple[str, int], int] = {}  # episodes so far per (task, session)

    def reject(
        file: Path, k: int | None, name: str | None, reasons: list[str], message: str,
        kind: type[XEmbodyError] = RecordingError,
    ) -> None:  # fmt: skip
        entry = QuarantinedEpisode(str(file), k, config.name, tuple(_one_line(r) for r in reasons))
        plan.bad.append(_Bad(entry, name, _one_line(message), kind))

    items = tracked(source.items(), None, "ingest: checking", "ep", enabled=progress)
    for index, (file, item) in enumerate(items):
        k = position.get(file, 0)
        position[file] = k + 1
        if isinstance(item, Rejected):
            at = None if item.episode is None else k
            reject(file, at, item.episode, [str(item.error)], str(item.error), type(item.error))
            continue
        episode_name = _episode_name(file, item.where)
        name = task or item.task
        if not name:
            raise ConfigError(
                f"{item.where}: the recording does not name its task; pass --task NAME"
            )
        if not _TASK_PATTERN.match(name):
            message = f"{item.where}, field 'task': not a usable name {name!r}"
            reject(file, k, episode_name, [message], message)
            continue
        try:
            native = source.convert(config, item, task=name, session=0, episode_id=k)
        except REJECTING_ERRORS as exc:
            reject(file, k, episode_name, [str(exc)], str(exc), type(exc))
            continue
        resampled = source.resampled(config, item)
        reasons = check_episode(config, native)
        if reasons:
            note = (
                f" (steps at the robot's {config.control_hz:g} Hz, after resampling the source)"
                if resampled
                else ""
            )
            reject(file, k, episode_name, reasons, f"{item.where}: {'; '.join(reasons)}{note}")
            continue
        plan.resampled += resampled
        j = seen_per_task.get(name, 0)
        seen_per_task[name] = j + 1
        block = j // int(episodes_per_session) if episodes_per_session else 0
        episode_id: int | None = None
        if session is not None:
            number = int(session) + block
        elif item.session is not None:
            number, episode_id = item.session, item.episode_id
        else:
            if name not in next_free:
                next_free[name] = _next_session(out_dir, config.name, name)
            number = next_free[name] + block
        if episode_id is None:
            episode_id = per_session.get((name, number), 0)
        per_session[(name, number)] = per_session.get((name, number), 0) + 1
        plan.accepted.append(
            _Accepted(
                index=index,
                task=name,
                session=number,
                episode_id=int(episode_id),
                instruction=instruction or item.instruction or default_instruction(name),
                steps=native.num_steps,
            )
        )
    return plan


#: Appended to every bad-recording error: what was (not) done and how to go on.
NOTHING_WRITTEN = (
    "nothing was written (ingest with --on-bad-recording quarantine to write the good episodes "
    "and list the bad ones in quarantine.json)"
)


def _refuse_bad(plan: _Plan) -> None:
    if not plan.bad:
        return
    first = plan.bad[0]
    more = len(plan.bad) - 1
    tail = f"; {more} more bad episode(s) or file(s)" if more else ""
    raise first.kind(f"{first.message}{tail}; {NOTHING_WRITTEN}")


def _check_targets(plan: _Plan, config: RobotConfig, out_dir: Path, overwrite: bool) -> None:
    """Refuse existing files (without ``overwrite``) and duplicate episode ids before writing."""
    seen: set[tuple[str, int, int]] = set()
    for a in plan.accepted:
        key = (a.task, a.session, a.episode_id)
        path = recording_path(out_dir, config.name, a.task, a.session)
        if key in seen:
            raise RecordingError(
                f"{path}, field 'episode_id': the input holds episode {a.episode_id} of this "
                "session twice; nothing was written"
            )
        seen.add(key)
        if path.exists() and not overwrite:
            raise RecordingError(
                f"{path}: recording already exists (pass --overwrite to replace it); nothing "
                "was written"
            )


class IngestFields(TypedDict, total=False):
    """The options :func:`ingest` and :func:`ingest_card` share (defaults: ``None``, except
    ``overwrite=False``, ``on_bad_recording="error"``, ``progress=False``): the ``task`` and
    ``instruction`` given to every episode (default: what the source says, else the defaults),
    the first ``session`` number and ``episodes_per_session``, ``overwrite`` existing recordings,
    ``on_bad_recording`` and ``progress`` (see :func:`ingest`)."""

    task: str | None
    instruction: str | None
    session: int | None
    episodes_per_session: int | None
    overwrite: bool
    on_bad_recording: str
    progress: bool


def ingest(
    robot: str,
    fmt: str,
    input_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    fps: float | None = None,
    registry: str | os.PathLike[str] | None = None,
    flip_images: bool | None = None,
    start: str = "native",
    **options: Unpack[IngestFields],
) -> IngestSummary:
    """Convert the recordings at ``input_path`` into native recordings under ``out``.

    ``start``: how the robot was placed at reset (``native`` or ``canonical``; docs/conventions.md,
    "Task geometry"), recorded in every episode: the source does not say. ``options``
    (:class:`IngestFields`): the task, instruction and sessions of the episodes, ``overwrite``,
    ``on_bad_recording``, and ``progress``: show the checking and the writing of the episodes
    (:mod:`xembody._progress`).

    See the module docstring for the checks, ``on_bad_recording`` and sessions, and
    :mod:`xembody.interchange.convert` for the field rules. Raises
    :class:`~xembody.errors.RecordingError` / ``ConfigError`` / ``DatasetError`` naming the file,
    the episode and the field; nothing is written then.
    """
    from xembody.interchange.convert import on_grid, source_times, to_native
    from xembody.robots.registry import load_registry

    config = load_registry(registry)[robot]
    _check_start(start)
    expert = f"ingest:{fmt}"

    def convert(config: RobotConfig, item: SourceEpisode, **fields: Any) -> Episode:
        return to_native(config, item, fps=fps, expert=expert, start=start, **fields)

    def resampled(config: RobotConfig, item: SourceEpisode) -> bool:
        return not on_grid(source_times(item, fps), config.control_hz)

    source = _Input(
        path=input_path,
        items=lambda: read_items(fmt, input_path, config, flip_images=flip_images),
        convert=convert,
        resampled=resampled,
        label=fmt,
    )
    return _ingest(config, source, out, **options)


def _ingest(
    config: RobotConfig,
    source: _Input,
    out: str | os.PathLike[str],
    *,
    task: str | None = None,
    instruction: str | None = None,
    session: int | None = None,
    episodes_per_session: int | None = None,
    overwrite: bool = False,
    on_bad_recording: str = "error",
    progress: bool = False,
) -> IngestSummary:
    """Both passes of one input (see :func:`ingest`); the defaults of :class:`IngestFields`."""
    from xembody._progress import progress_bar

    if on_bad_recording not in BAD_RECORDING_POLICIES:
        raise ConfigError(
            f"--on-bad-recording: expected one of {', '.join(BAD_RECORDING_POLICIES)}, found "
            f"{on_bad_recording!r}"
        )
    if task is not None and not _TASK_PATTERN.match(task):
        raise ConfigError(
            f"--task: expected a name of letters, digits, '_', '-' or '.', found {task!r}"
        )
    if session is not None and (isinstance(session, bool) or int(session) < 0):
        raise ConfigError(f"--session: expected an integer >= 0, found {session!r}")
    if episodes_per_session is not None and int(episodes_per_session) < 1:
        raise ConfigError(
            f"--episodes-per-session: expected an integer >= 1, found {episodes_per_session!r}"
        )
    out_dir = Path(out)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"--out: {out_dir} is not a directory")
    plan = _plan(
        config, source, out_dir, task=task, instruction=instruction, session=session,
        episodes_per_session=episodes_per_session, progress=progress,
    )  # fmt: skip
    if on_bad_recording == "error":
        _refuse_bad(plan)
    if not plan.accepted:
        if plan.bad:
            first = plan.bad[0]
            raise first.kind(
                f"{source.path}: no good episodes, all {len(plan.bad)} bad episode(s) or file(s) "
                f"quarantined (first: {first.message}); nothing was written"
            )
        raise RecordingError(f"{source.path}: no episodes of robot {config.name!r} found")
    _check_targets(plan, config, out_dir, overwrite)

    # second pass: read again, write the accepted episodes
    todo = {a.index: a for a in plan.accepted}
    writers: dict[tuple[str, int], RecordingWriter] = {}
    counts: dict[tuple[str, int], list[int]] = {}
    bar = progress_bar(len(todo), "ingest: writing", "ep", enabled=progress)
    try:
        for index, (_, item) in enumerate(source.items()):
            accepted = todo.get(index)
            if accepted is None:
                continue
            if isinstance(item, Rejected):  # pragma: no cover - the input changed under us
                raise RecordingError(f"{item.error} (the input changed while it was ingested)")
            key = (accepted.task, accepted.session)
            if key not in writers:
                path = recording_path(out_dir, config.name, accepted.task, accepted.session)
                writer = RecordingWriter(
                    path,
                    robot=config.name,
                    task=accepted.task,
                    session=accepted.session,
                    overwrite=overwrite,
                )
                writer.open()
                writers[key] = writer
                counts[key] = [0, 0]
            native = source.convert(
                config,
                item,
                task=accepted.task,
                session=accepted.session,
                episode_id=accepted.episode_id,
                instruction=accepted.instruction,
            )
            writers[key].append(native)
            counts[key][0] += 1
            counts[key][1] += native.num_steps
            bar.update(1)
        if sum(c[0] for c in counts.values()) != len(todo):  # pragma: no cover - input changed
            raise RecordingError(f"{source.path}: the input changed while it was ingested")
    except BaseException:
        for writer in writers.values():
            writer.abort()
        raise
    for writer in writers.values():
        writer.close()
    bar.close()
    files = tuple((writers[key].path, counts[key][0], counts[key][1]) for key in sorted(writers))
    quarantine_file = None
    if on_bad_recording == "quarantine":
        quarantine_file = _write_quarantine(out_dir, config, source.label, source.path, plan)
    return IngestSummary(
        robot=config.name,
        files=files,
        resampled=plan.resampled,
        quarantined=tuple(b.entry for b in plan.bad),
        quarantine_file=quarantine_file,
    )


def _write_quarantine(
    out_dir: Path, config: RobotConfig, fmt: str, input_path: str | os.PathLike[str], plan: _Plan
) -> Path:
    """``<out>/quarantine.json``: build's entry format plus the episode's name in its file."""
    from xembody._atomic import atomic_write_text

    document = {
        "robot": config.name,
        "format": fmt,
        "input": str(input_path),
        "num_ingested": len(plan.accepted),
        "num_quarantined": len(plan.bad),
        "episodes": [{**b.entry.to_dict(), "episode": b.episode} for b in plan.bad],
    }
    path = out_dir / QUARANTINE_FILE
    atomic_write_text(path, json.dumps(document, indent=2) + "\n")
    return path


def _check_start(start: str) -> None:
    from xembody.collect.recording import START_MODES
    from xembody.errors import check_choice

    check_choice("--start", start, START_MODES)


def _check_identity(card: Any, where: str, config: RobotConfig) -> None:
    """A card that names the robot's URDF by hash must name the registry's file."""
    from xembody.normalize.card import urdf_sha256

    for i, identity in enumerate(card.robots):
        if identity.name != config.name or identity.urdf_sha256 is None:
            continue
        found = urdf_sha256(config.urdf_path)
        if identity.urdf_sha256 != found:
            raise ConfigError(
                f"{where}, field 'robots[{i}].urdf_sha256': the card's URDF "
                f"({identity.urdf_sha256[:12]}...) is not the registry's {config.urdf_path} "
                f"({found[:12]}...); the data was recorded with other kinematics"
            )


def card_items(
    card: Any, input_path: str | os.PathLike[str], layout: str | None = None
) -> Iterator[tuple[Path, Any]]:
    """``(input, CardRecord or Rejected)`` of every episode of the dataset at ``input_path``,
    read by the audit's source readers (``layout``: ``rlds``, ``lerobot`` or ``recordings``;
    detected when None). A step field ``reward`` becomes the episode's reward."""
    from xembody.interchange.audit.sources import open_source
    from xembody.interchange.ingest.card import CardRecord

    root = Path(input_path)
    raw = open_source(root, layout)
    episodes = raw.read()
    while True:
        try:
            where, arrays = next(episodes)
        except StopIteration:
            return
        except REJECTING_ERRORS as exc:
            yield root, Rejected(root, None, exc)
            return
        reward = arrays.get("reward")
        yield (
            root,
            CardRecord(
                where=where,
                arrays=arrays,
                reward=None if reward is None else np.asarray(reward, dtype=np.float64).reshape(-1),
            ),
        )


def ingest_card(
    card_path: str | os.PathLike[str],
    input_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    robot: str | None = None,
    layout: str | None = None,
    registry: str | os.PathLike[str] | None = None,
    start: str = "native",
    **options: Unpack[IngestFields],
) -> IngestSummary:
    """``xembody ingest --card``: convert the dataset at ``input_path`` in the conventions of the
    card at ``card_path`` into native recordings of its robot under ``out``.

    The robot is ``robot`` (a registered name), else the card's only robot. Conversion rules:
    :mod:`xembody.interchange.ingest.card`; checks, two passes, quarantine, sessions and
    progress as for :func:`ingest`. A convention the conversion needs that the card leaves
    undetermined is refused naming the card field
    (:class:`~xembody.interchange.ingest.card.CardConventionError`), before anything is written.
    """
    from xembody.interchange.convert import on_grid
    from xembody.interchange.ingest.card import card_to_native
    from xembody.normalize.card import load_card
    from xembody.robots.registry import load_registry

    card = load_card(card_path)
    where = str(card_path)
    if robot is None:
        names = [r.name for r in card.robots]
        if len(names) != 1:
            raise ConfigError(
                f"{where}, field 'robots': names {names or 'no robot'}; pass --robot NAME (a "
                "registered robot) to say which robot the data is of"
            )
        robot = names[0]
    config = load_registry(registry)[robot]
    _check_start(start)
    _check_identity(card, where, config)
    rate = card.conventions.control_hz

    def convert(config: RobotConfig, item: Any, **fields: Any) -> Episode:
        return card_to_native(
            card, where, config, item, expert="ingest:card", start=start, **fields
        )

    def resampled(config: RobotConfig, item: Any) -> bool:
        from xembody.interchange.ingest.card import foreign_episode

        stamps = foreign_episode(card, item).timestamps
        if stamps is None:
            return abs(float(rate) - config.control_hz) > 1e-9  # type: ignore[arg-type]
        return not on_grid(np.asarray(stamps), config.control_hz)

    source = _Input(
        path=input_path,
        items=lambda: card_items(card, input_path, layout),
        convert=convert,
        resampled=resampled,
        label="card",
    )
    return _ingest(config, source, out, **options)


__all__ = [
    "BAD_RECORDING_POLICIES",
    "FORMATS",
    "QUARANTINE_FILE",
    "IngestFields",
    "IngestSummary",
    "card_items",
    "default_instruction",
    "ingest",
    "ingest_card",
    "read_items",
    "read_source",
]
