"""The first pass of a build: read every recording (no pixels), check, convert, split, count.

:func:`make_plan` returns a :class:`BuildPlan`: the accepted episodes with their split, their
state/action arrays, the quarantined episodes with reasons, and the train-split statistics. The
second pass (:mod:`xembody.rlds.xdemo`) only reads images and writes examples. Numeric results are
cached per process by (file, size, mtime, episode), so building several configs in one process
runs forward kinematics once per episode.
"""

from __future__ import annotations

import os
from collections import Counter, defaultdict
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from xembody.collect.recording import list_recordings, read_episode, read_header
from xembody.errors import DatasetError, RecordingError, XEmbodyError
from xembody.rlds.convert import ConvertedEpisode, check_episode, check_widths, convert_numeric
from xembody.rlds.splits import TEST, TRAIN, VAL, assign_sessions
from xembody.robots.config import RobotConfig


@dataclass(frozen=True)
class QuarantinedEpisode:
    """An episode (or whole file, ``episode_id`` None) left out, and why."""

    file_path: str
    episode_id: int | None
    embodiment: str
    reasons: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "file_path": self.file_path,
            "episode_id": self.episode_id,
            "embodiment": self.embodiment,
            "reasons": list(self.reasons),
        }


@dataclass(frozen=True, eq=False)
class PlannedEpisode:
    """One accepted episode: where it is, what it is, and its numeric arrays."""

    key: str
    file_path: str
    episode_id: int
    embodiment: str
    task: str
    session_id: str
    success: bool
    num_steps: int
    has_wrist_image: bool
    numeric: ConvertedEpisode
    instruction: str = ""
    start: str = "native"
    has_image: bool = False


@dataclass(frozen=True, eq=False)
class BuildPlan:
    """What one config's build will write (see the module docstring)."""

    embodiments: tuple[str, ...]
    episodes: Mapping[str, PlannedEpisode]
    session_split: Mapping[str, str]
    splits: Mapping[str, tuple[str, ...]]  # train/val/test -> episode keys, sorted
    quarantine: tuple[QuarantinedEpisode, ...]
    statistics: Any  # xembody.normalize.DatasetStatistics, or None without train episodes
    clipped_count: np.ndarray  # (7,)
    outlier_count: np.ndarray  # (7,)
    skipped_files: tuple[str, ...] = field(default=())  # recordings of other embodiments

    def counts(self) -> dict[tuple[str, str], dict[str, int]]:
        """``{(embodiment, task): {episodes, successes, steps}}`` over all accepted episodes."""
        out: dict[tuple[str, str], Counter[str]] = defaultdict(Counter)
        for ep in self.episodes.values():
            c = out[(ep.embodiment, ep.task)]
            c["episodes"] += 1
            c["successes"] += int(ep.success)
            c["steps"] += ep.num_steps
        return {k: dict(v) for k, v in sorted(out.items())}


_CACHE: dict[tuple[Any, ...], tuple[Any, ...]] = {}


def _file_key(path: Path) -> tuple[str, int, int]:
    st = path.stat()
    return (str(path.resolve()), st.st_size, st.st_mtime_ns)


def _process_file(
    path: str, config: RobotConfig, rotation: str
) -> list[tuple[int, Any, ConvertedEpisode | None, tuple[str, ...]]]:
    """``[(episode_id, meta-or-None, numeric-or-None, reasons)]`` for one recording file."""
    out: list[tuple[int, Any, ConvertedEpisode | None, tuple[str, ...]]] = []
    header = read_header(path)
    for episode_id in header.episode_ids:
        try:
            episode = read_episode(path, episode_id, images=False, sim=False)
        except RecordingError as exc:
            out.append((episode_id, None, None, (str(exc),)))
            continue
        reasons = check_episode(config, episode)
        cameras = _camera_shapes(path, episode_id)
        reasons += [r for r in cameras[1]]
        reasons += check_widths(episode)
        if reasons:
            out.append((episode_id, episode.meta, None, tuple(reasons)))
            continue
        try:
            numeric = convert_numeric(config, episode, rotation)
        except XEmbodyError as exc:
            out.append((episode_id, episode.meta, None, (f"conversion: {exc}",)))
            continue
        out.append((episode_id, (episode.meta, cameras[0]), numeric, ()))
    return out


def _camera_shapes(path: str, episode_id: int) -> tuple[tuple[str, ...], list[str]]:
    """Camera names of an episode and problems with their arrays (shape/dtype, no decoding)."""
    import h5py

    names: list[str] = []
    problems: list[str] = []
    with h5py.File(path, "r") as f:
        group = f[f"episode_{episode_id}"]
        steps = group["joint_positions"].shape[0]
        for name, ds in group.get("images", {}).items():
            names.append(name)
            shape = getattr(ds, "shape", None)
            if getattr(ds, "dtype", None) != np.uint8 or shape is None or len(shape) != 4:
                problems.append(f"images/{name}: expected (T, H, W, 3) uint8, found {shape}")
            elif shape[0] != steps or shape[3] != 3:
                problems.append(f"images/{name}: expected ({steps}, H, W, 3), found {shape}")
    return tuple(names), problems


def make_plan(
    raw_dir: str | os.PathLike[str],
    configs: Mapping[str, RobotConfig],
    *,
    rotation: str = "rpy",
    workers: int = 1,
    progress: bool = False,
) -> BuildPlan:
    """Plan a build of the embodiments in ``configs`` from ``raw_dir`` (see the module docstring)."""
    from xembody.normalize.statistics import StatisticsAccumulator
    from xembody.rlds.convert import third_person_camera, wrist_camera

    paths = list_recordings(raw_dir)
    quarantine: list[QuarantinedEpisode] = []
    mine: list[tuple[Path, str]] = []
    skipped: list[str] = []
    for path in paths:
        try:
            header = read_header(path)
        except RecordingError as exc:
            robot = path.parent.parent.name
            if robot in configs:
                quarantine.append(QuarantinedEpisode(str(path), None, robot, (str(exc),)))
            continue
        if header.robot != path.parent.parent.name or header.task != path.parent.name:
            quarantine.append(
                QuarantinedEpisode(
                    str(path),
                    None,
                    header.robot,
                    (
                        f"file attributes say robot {header.robot!r}, task {header.task!r}; the "
                        f"path says {path.parent.parent.name!r}, {path.parent.name!r}",
                    ),
                )
            )
            continue
        if header.robot in configs:
            mine.append((path, header.robot))
        else:
            skipped.append(str(path))
    results: dict[str, list[tuple[int, Any, ConvertedEpisode | None, tuple[str, ...]]]] = {}
    todo: list[tuple[Path, str]] = []
    for path, robot in mine:
        cached = _CACHE.get((*_file_key(path), robot, rotation, repr(configs[robot])))
        if cached is not None:
            results[str(path)] = list(cached)
        else:
            todo.append((path, robot))
    bar = _progress(len(todo), "reading recordings", progress)
    if workers > 1 and len(todo) > 1:
        from xembody._threads import worker_pool

        with worker_pool(workers) as pool:  # spawned: never fork a process running TF
            futures = [
                (p, r, pool.submit(_process_file, str(p), configs[r], rotation)) for p, r in todo
            ]
            for path, robot, future in futures:
                results[str(path)] = future.result()
                _CACHE[(*_file_key(path), robot, rotation, repr(configs[robot]))] = tuple(
                    results[str(path)]
                )
                bar.update(1)
    else:
        for path, robot in todo:
            results[str(path)] = _process_file(str(path), configs[robot], rotation)
            _CACHE[(*_file_key(path), robot, rotation, repr(configs[robot]))] = tuple(
                results[str(path)]
            )
            bar.update(1)
    bar.close()

    episodes: dict[str, PlannedEpisode] = {}
    clipped = np.zeros(7, dtype=np.int64)
    outliers = np.zeros(7, dtype=np.int64)
    for path, robot in mine:
        for episode_id, info, numeric, reasons in results[str(path)]:
            if numeric is None:
                quarantine.append(QuarantinedEpisode(str(path), episode_id, robot, reasons))
                continue
            meta, cameras = info
            episodes[meta.key] = PlannedEpisode(
                key=meta.key,
                file_path=str(path),
                episode_id=episode_id,
                embodiment=robot,
                task=meta.task,
                session_id=meta.session_id,
                success=meta.success,
                num_steps=int(numeric.state.shape[0]),
                has_wrist_image=wrist_camera(dict.fromkeys(cameras)) is not None,
                has_image=third_person_camera(dict.fromkeys(cameras)) is not None,
                numeric=numeric,
                instruction=meta.instruction,
                start=meta.start,
            )
            # masked dims (not commanded, e.g. fetch's rotation) are not counted
            mask = np.asarray(configs[robot].action_mask, dtype=np.int64)
            clipped += numeric.clipped_count * mask
            outliers += numeric.outlier_count * mask

    session_split = assign_sessions({(e.embodiment, e.session_id) for e in episodes.values()})
    by_split: dict[str, list[str]] = defaultdict(list)
    for key in sorted(episodes):
        by_split[session_split[episodes[key].session_id]].append(key)
    out_splits: dict[str, tuple[str, ...]] = {
        name: tuple(by_split[name]) for name in (TRAIN, VAL, TEST) if by_split.get(name)
    }

    statistics = None
    train = out_splits.get(TRAIN, ())
    if train:
        acc = StatisticsAccumulator()
        for key in train:
            ep = episodes[key]
            acc.add_episode(
                ep.embodiment,
                ep.numeric.action,
                ep.numeric.state,
                configs[ep.embodiment].action_mask,
            )
        statistics = acc.result({"split": TRAIN, "action": "stored (scaled) action, all T steps"})
    return BuildPlan(
        embodiments=tuple(configs),
        episodes=episodes,
        session_split=session_split,
        splits=out_splits,
        quarantine=tuple(quarantine),
        statistics=statistics,
        clipped_count=clipped,
        outlier_count=outliers,
        skipped_files=tuple(skipped),
    )


#: What a build does with a bad recording: stop with an error (nothing written) or leave the
#: episode out and list it in ``quarantine.json``.
BAD_RECORDING_POLICIES: tuple[str, ...] = ("error", "quarantine")


def _one_line(text: str) -> str:
    return " ".join(text.split())


def quarantine_message(entry: QuarantinedEpisode) -> str:
    """One line naming the file, the episode (if any) and the field of the first reason."""
    reason = _one_line(entry.reasons[0]) if entry.reasons else "rejected"
    if reason.startswith(entry.file_path):
        return reason  # a RecordingError: already "<file>, episode_<id>, field '<f>': ..."
    if entry.episode_id is None:
        return f"{entry.file_path}: {reason}"
    return f"{entry.file_path}, episode_{entry.episode_id}: {reason}"


def bad_recording_error(plan: BuildPlan) -> RecordingError | None:
    """The error a build with ``on_bad_recording="error"`` raises for ``plan`` (None: all good)."""
    if not plan.quarantine:
        return None
    first = quarantine_message(plan.quarantine[0])
    more = len(plan.quarantine) - 1
    tail = f"; {more} more bad episode(s) or file(s)" if more else ""
    return RecordingError(
        f"{first}{tail}; nothing was written (build with --on-bad-recording quarantine to leave "
        "bad episodes out and list them in quarantine.json)"
    )


def no_episodes_error(
    plan: BuildPlan, config: str, raw_dir: str | os.PathLike[str]
) -> DatasetError:
    """The error for a config whose plan has no accepted episode."""
    reasons = "; ".join(quarantine_message(q) for q in plan.quarantine[:3])
    return DatasetError(
        f"config {config!r}: no valid episodes for {list(plan.embodiments)} under "
        f"{raw_dir}" + (f" (quarantined: {reasons})" if reasons else "")
    )


def _progress(total: int, desc: str, enabled: bool) -> Any:
    from xembody._progress import progress_bar

    return progress_bar(total, desc, "file", enabled=enabled and total > 0, leave=False)


__all__ = [
    "BAD_RECORDING_POLICIES",
    "BuildPlan",
    "PlannedEpisode",
    "QuarantinedEpisode",
    "bad_recording_error",
    "make_plan",
    "no_episodes_error",
    "quarantine_message",
]
