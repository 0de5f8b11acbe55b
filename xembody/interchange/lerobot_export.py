"""``xembody export lerobot``: a built ``xdemo/<config>`` as a LeRobotDataset v3.0 directory.

The prepared TFDS directory ``<data_dir>/xdemo/<config>/<version>`` is read with
``tfds.builder_from_directory`` (no builder code, no registry needed). ``split`` picks what is
written: ``train`` (the default), ``val``, ``test`` or ``all`` (train, val, test in that order).
LeRobot 0.4.4 trains on every episode of a dataset directory (``lerobot-train`` reads no split;
its own ``split_dataset`` writes one directory per split), so one export holds one split and
``lerobot-train`` on the default export sees train only. ``info.json`` ``splits`` gives the
episode ranges of what was written (``mini`` and ``test_<robot>`` are subsets and are not
repeated). Layout: :mod:`xembody.interchange.lerobot_format`.
Two passes over the TFDS files: the first keeps the numeric arrays (small), the second streams the
PNG frames into ``data/chunk-CCC/file-FFF.parquet`` files that roll over at LeRobot's 100 MB, so
memory does not grow with the pixels.

Frame features (``meta/info.json``):

=================================  =========  =========================================
``observation.state``              float32    (8,) ``[x, y, z, qx, qy, qz, qw, gripper_width]``
``observation.joint_state``        float32    (J,) native joints (registry names; ``all``:
                                              padded to the largest DoF, ``joint_<i>``)
``joint_state_mask``               bool       (J,) ``all`` only: true for a real joint (no
                                              ``observation.`` prefix: not a policy input)
``observation.environment_state``  float32    (K,) task object poses, 7 per object (only if
                                              any episode has objects); zero-padded.
                                              LeRobot's name for environment state (ACT /
                                              Diffusion read it as the ENV feature)
``action``                         float32    (7,) scaled common action (docs/conventions.md)
``raw_action``                     float32    (A,) robot-native command, zero-padded to the
                                              longest; per-episode length in the episodes table
``next.reward``                    float32    reward for the action taken at this frame
                                              (format 2: the last frame adds the terminal
                                              step's, so the episode return is kept)
``next.done``                      bool       true on the last frame of an episode
``is_terminal``                    bool       last frame: the episode ended by
                                              success/failure (not by the time limit)
``observation.images.image``       image      third-person camera (PNG in the parquet)
``observation.images.wrist_image`` image      eye-in-hand camera (only if any episode has one)
=================================  =========  =========================================

plus LeRobot's ``timestamp`` (``frame_index / fps``), ``frame_index``, ``episode_index``,
``index`` and ``task_index``.

**One frame per action.** LeRobot's convention is that every frame's ``action`` is the action
taken from that frame's observation, with ``next.done`` on the last frame. An ``xdemo`` 3.0.0
episode of ``T`` steps is ``T`` such frames (every stored action was executed); the pose its last
action reached goes to the episodes table (``xembody/final_state``,
``xembody/final_joint_state``), so ``xembody ingest`` restores each episode exactly (export
format 3). A build older than 3.0.0 ends each episode on a zero-motion placeholder: its ``T - 1``
frames go to ``data/`` and step ``T - 1`` to ``meta/xembody_terminal.parquet``
(:data:`~xembody.interchange.lerobot_format.TERMINAL_PATH`, export format 2), so
``lerobot-train`` never sees the placeholder as a target.

The LeRobot *task* is the language instruction. The episodes table carries LeRobot's columns,
per-episode ``stats/<feature>/<stat>`` (images included: per-channel statistics of up to
:data:`IMAGE_STAT_FRAMES` frames of that episode) and ``xembody/...`` columns (embodiment, task,
episode and session ids, success, terminated, split, dof, raw_action_dim, object_state_dim,
has_image, has_wrist_image, has_joint_state, file_path) so :mod:`xembody.interchange.ingest` can restore native
episodes; ``meta/xembody.json`` keeps the xdemo metadata (conventions, action bounds, source
version), the split episode lists and ``export_format``; ``meta/embodiment.json`` is the build's
embodiment card (:mod:`xembody.normalize.card`).

Statistics (``meta/stats.json``, and per episode): over the exported frames only; every non-bool
feature (LeRobot normalizes by feature; a bool one cannot be normalized). Zero padding is left
out: in ``all`` a ``observation.joint_state`` column counts only the frames of robots that have
that joint, ``raw_action`` and ``observation.environment_state`` columns only the episodes that
fill them. Splits: LeRobot ignores ``info.json`` ``splits`` (kept as episode ranges); select them
with ``LeRobotDataset(..., episodes=...)`` from ``meta/xembody.json`` ``splits``
(docs/consumers.md).
Values are the float32 ones of ``xdemo``.
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from xembody._atomic import replace_directory
from xembody.errors import DatasetError
from xembody.interchange import lerobot_format as lr
from xembody.normalize.card import CARD_FILE as EMBODIMENT_CARD

SPLIT_ORDER: tuple[str, ...] = ("train", "val", "test")
#: LeRobot's environment-state feature (``OBS_ENV_STATE``): where ACT / Diffusion read it.
ENV_STATE = "observation.environment_state"
#: Not under ``observation.``: LeRobot makes every ``observation.*`` key a normalized policy input.
JOINT_MASK = "joint_state_mask"
CAMERAS: tuple[str, ...] = ("image", "wrist_image")
#: At most this many frames per episode are decoded for the image statistics.
IMAGE_STAT_FRAMES = 16


@dataclass(frozen=True)
class ExportSummary:
    """What :func:`export_lerobot` wrote."""

    root: Path
    config: str
    num_episodes: int
    num_frames: int
    num_tasks: int
    fps: int
    cameras: tuple[str, ...]
    num_bytes: int
    seconds: float
    split: str = "train"
    export_format: int = lr.EXPORT_FORMAT

    def lines(self) -> list[str]:
        return [
            f"wrote LeRobot v3.0 dataset {self.root} from xdemo/{self.config}",
            f"  {self.num_episodes} episodes, {self.num_frames} frames, {self.num_tasks} tasks, "
            f"{self.fps} fps, cameras: {', '.join(self.cameras) or 'none'}",
            f"  split {self.split}; one frame per action"
            + (
                f" (each episode's terminal observation, no action, is in {lr.TERMINAL_PATH})"
                if self.export_format == 2
                else ", every one executed"
            ),
            f"  {self.num_bytes / 1e6:.2f} MB in {self.seconds:.1f} s",
        ]


def _episodes(builder: Any, split: str, *, images: bool) -> Iterator[dict[str, Any]]:
    """Episodes of one split in file order, steps batched into arrays.

    ``images=False``: everything but the camera frames (dropped episode by episode, so a pass
    holds no pixels). ``images=True``: only the episode id and the still PNG-encoded frames
    ``{"episode_id", "image", "wrist_image"}``.
    """
    import tensorflow_datasets as tfds

    skip = tfds.decode.SkipDecoding()
    present = [c for c in CAMERAS if c in builder.info.features["steps"]["observation"]]
    decoders = {"steps": {"observation": dict.fromkeys(present, skip)}} if present else None
    ds = builder.as_dataset(split=split, shuffle_files=False, decoders=decoders)
    # one batch holding every step (batch sizes beyond the episode length cost nothing here;
    # a map over the steps before batching would make TF preallocate the full batch size)
    ds = ds.map(lambda e: {**e, "steps": e["steps"].batch(1 << 30).get_single_element()})
    for episode in tfds.as_numpy(ds):
        observation = episode["steps"]["observation"]
        frames = {camera: observation.pop(camera) for camera in present}
        if images:
            yield {"episode_id": episode["episode_metadata"]["episode_id"], **frames}
        else:
            yield episode


def _text(value: Any) -> str:
    return value.decode("utf-8") if isinstance(value, bytes) else str(value)


def _pad(rows: np.ndarray, width: int) -> np.ndarray:
    out = np.zeros((rows.shape[0], width), dtype=np.float32)
    out[:, : rows.shape[1]] = rows[:, :width]
    return out


def _width(ep: dict[str, Any], key: str, stored: np.ndarray) -> int:
    """The real columns of a zero-padded feature (``episode_metadata/<key>``, xdemo >= 2.0.0)."""
    value = ep["episode_metadata"].get(key)
    return int(value) if value is not None else int(stored.shape[1])


def export_lerobot(
    dataset: str,
    out: str | os.PathLike[str],
    *,
    data_dir: str | os.PathLike[str] | None = None,
    overwrite: bool = False,
    split: str = "train",
    progress: bool = False,
) -> ExportSummary:
    """Write the ``split`` episodes (``train``, ``val``, ``test`` or ``all``) of
    ``xdemo/<config>`` from ``data_dir`` as a LeRobot v3.0 dataset at ``out``.

    ``data_dir`` defaults to ``$TFDS_DATA_DIR`` or ``~/tensorflow_datasets``. The dataset is
    written to ``<out>.tmp-<pid>`` and renamed onto ``out``; an existing ``out`` is replaced only
    with ``overwrite``. ``progress``: show the reading and the writing of the episodes
    (:mod:`xembody._progress`).
    """
    from xembody._progress import tracked
    from xembody.rlds.locate import locate

    if split not in (*SPLIT_ORDER, "all"):
        raise DatasetError(
            f"--split: expected one of {', '.join((*SPLIT_ORDER, 'all'))}, found {split!r}"
        )
    start = time.perf_counter()
    location = locate(dataset, data_dir)
    config, source = location.config, location.path
    target = Path(out)
    if target.exists() and not overwrite:
        raise DatasetError(f"--out: {target} already exists (pass --overwrite to replace it)")
    import tensorflow_datasets as tfds

    builder = tfds.builder_from_directory(str(source))
    meta = dict(builder.info.metadata or {})
    wanted = SPLIT_ORDER if split == "all" else (split,)
    splits = [s for s in wanted if s in builder.info.splits]
    if not splits:
        found = ", ".join(sorted(builder.info.splits)) or "none"
        raise DatasetError(f"{source}: no {'/'.join(wanted)} split to export (splits: {found})")

    total = sum(int(builder.info.splits[name].num_examples) for name in splits)
    episodes: list[dict[str, Any]] = []
    read = ((name, ep) for name in splits for ep in _episodes(builder, name, images=False))
    for name, ep in tracked(read, total, "export lerobot: reading", "ep", enabled=progress):
        ep["split"] = name
        episodes.append(ep)
    if not episodes:
        raise DatasetError(f"{source}: the dataset has no episodes")
    pooled = "joint_state_mask" in episodes[0]["steps"]["observation"]
    # xdemo >= 3.0.0: every step executed (format 3); older builds end on a placeholder (format 2)
    with_final = "final_state" in episodes[0]["episode_metadata"]
    fmt = lr.EXPORT_FORMAT if with_final else 2
    fps = _rate(episodes)
    joint_dim = int(episodes[0]["steps"]["observation"]["joint_state"].shape[1])
    for e in episodes:
        e["raw_dim"] = _width(e, "raw_action_dim", e["steps"]["raw_action"])
        e["obj_dim"] = _width(e, "object_state_dim", e["steps"]["observation"]["object_state"])
    raw_dim = max(e["raw_dim"] for e in episodes)
    obj_dim = max(e["obj_dim"] for e in episodes)
    has_image = any(bool(e["episode_metadata"]["has_image"]) for e in episodes)
    has_wrist = any(bool(e["episode_metadata"]["has_wrist_image"]) for e in episodes)
    observation_features = builder.info.features["steps"]["observation"]
    image_shape = [int(v) for v in meta.get("image_size") or (0, 0)] + [3]
    if image_shape[0] == 0 and "image" in observation_features:
        image_shape = list(observation_features["image"].shape)
    joint_names = _joint_names(config, joint_dim, pooled)

    features: dict[str, dict[str, Any]] = {
        "observation.state": {"dtype": "float32", "shape": [8],
                              "names": ["x", "y", "z", "qx", "qy", "qz", "qw", "gripper_width"]},
        "observation.joint_state": {"dtype": "float32", "shape": [joint_dim], "names": joint_names},
    }  # fmt: skip
    if pooled:
        features[JOINT_MASK] = {"dtype": "bool", "shape": [joint_dim], "names": joint_names}
    if obj_dim:
        features[ENV_STATE] = {
            "dtype": "float32", "shape": [obj_dim], "names": [f"object_{i}" for i in range(obj_dim)]
        }  # fmt: skip
    features["action"] = {
        "dtype": "float32", "shape": [7],
        "names": ["dx", "dy", "dz", "droll", "dpitch", "dyaw", "gripper"],
    }  # fmt: skip
    features["raw_action"] = {
        "dtype": "float32", "shape": [raw_dim], "names": [f"raw_{i}" for i in range(raw_dim)]
    }  # fmt: skip
    features["next.reward"] = {"dtype": "float32", "shape": [1], "names": None}
    features["next.done"] = {"dtype": "bool", "shape": [1], "names": None}
    features["is_terminal"] = {"dtype": "bool", "shape": [1], "names": None}
    cameras: list[str] = []
    for camera, present in (("image", has_image), ("wrist_image", has_wrist)):
        if present:
            cameras.append(camera)
            features[f"observation.images.{camera}"] = {
                "dtype": "image", "shape": image_shape, "names": ["height", "width", "channels"]
            }  # fmt: skip
    features.update({k: dict(v) for k, v in lr.DEFAULT_FEATURES.items()})

    tasks: list[str] = []
    for ep in episodes:
        steps = ep["steps"]
        text = _text(steps["language_instruction"][0]) if len(steps["action"]) else ""
        ep["instruction"] = text
        if text not in tasks:
            tasks.append(text)

    tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    numeric: dict[str, list[np.ndarray]] = {}
    valid: dict[str, list[np.ndarray]] = {}  # per column: which rows are real (not padding)
    rows: list[dict[str, Any]] = []
    image_samples: dict[str, list[np.ndarray]] = {c: [] for c in cameras}
    terminal: list[dict[str, Any]] = []  # each episode's terminal step (one-row columns)
    writer = lr.FrameFileWriter(tmp, features, lr.DATA_FILES_SIZE_IN_MB)
    try:
        index = 0
        pixels = (p for name in splits for p in _episodes(builder, name, images=True))
        paired = tracked(zip(episodes, pixels, strict=True), len(episodes),
                         "export lerobot: writing", "ep", enabled=progress)  # fmt: skip
        for episode_index, (ep, frames) in enumerate(paired):
            info = ep["episode_metadata"]
            if frames["episode_id"] != info["episode_id"]:
                raise DatasetError(  # pragma: no cover - TFDS reads files in a fixed order
                    f"{source}: second pass met episode {frames['episode_id']!r}, expected "
                    f"{info['episode_id']!r}"
                )
            steps = _frame_columns(ep, episode_index, index, tasks, fps, raw_dim, obj_dim, pooled)
            encoded = {camera: [bytes(b) for b in frames[camera]] for camera in cameras}
            for camera in cameras:
                key = f"observation.images.{camera}"
                steps[key] = [
                    {"bytes": b, "path": lr.IMAGE_PATH.format(
                        image_key=key, episode_index=episode_index, frame_index=i)}
                    for i, b in enumerate(encoded[camera])
                ]  # fmt: skip
            where = f"{source}, episode {episode_index} ({_text(info['episode_id'])})"
            if with_final:
                columns = steps
            else:
                columns, last = _split_terminal(steps, where)
                terminal.append(last)
            T = len(columns["frame_index"])
            real = _real_columns(ep, T, raw_dim, obj_dim)
            for name, values in columns.items():
                if features[name]["dtype"] in ("bool", "image"):
                    continue  # no statistics of a bool feature; images: sampled below
                numeric.setdefault(name, []).append(values)
                if name in real:
                    valid.setdefault(name, []).append(real[name])
            episode_images: dict[str, np.ndarray] = {}
            for camera in cameras:
                pick = np.unique(np.linspace(0, T - 1, min(T, IMAGE_STAT_FRAMES)).astype(int))
                sampled = np.stack([lr.decode_image(encoded[camera][i], where) for i in pick])
                image_samples[camera].extend(sampled)
                episode_images[f"observation.images.{camera}"] = sampled
            chunk, file = writer.write(columns)
            row = _episode_row(ep, episode_index, index, T, chunk, file, columns, features)
            if with_final:
                row[lr.FINAL_STATE] = np.asarray(info["final_state"], np.float32).tolist()
                row[lr.FINAL_JOINT_STATE] = np.asarray(
                    info["final_joint_state"], np.float32
                ).tolist()
                row[lr.FINAL_OBJECT_STATE] = np.asarray(info["final_object_state"], np.float32)[
                    : ep["obj_dim"]
                ].tolist()
            for key, sampled in episode_images.items():
                for stat, value in lr.image_stats(sampled, T).items():
                    row[f"stats/{key}/{stat}"] = value
            rows.append(row)
            index += T
        writer.close()

        stats_all: dict[str, Any] = {}
        for name, parts in numeric.items():
            values = np.concatenate([np.asarray(p).reshape(len(p), -1) for p in parts])
            rows_real = np.concatenate(valid[name]) if name in valid else None
            stats_all[name] = lr.feature_stats(values, rows_real)
        for camera in cameras:
            stats_all[f"observation.images.{camera}"] = lr.image_stats(
                np.stack(image_samples[camera]), index
            )
        split_ranges: dict[str, str] = {}
        for name in splits:
            ids = [i for i, e in enumerate(episodes) if e["split"] == name]
            if ids:
                split_ranges[name] = f"{ids[0]}:{ids[-1] + 1}"
        embodiments = sorted({r["xembody/embodiment"] for r in rows})
        info_json = {
            "codebase_version": lr.CODEBASE_VERSION,
            "robot_type": config if not pooled else "mixed:" + "+".join(embodiments),
            "total_episodes": len(episodes),
            "total_frames": index,
            "total_tasks": len(tasks),
            "chunks_size": lr.CHUNKS_SIZE,
            "data_files_size_in_mb": lr.DATA_FILES_SIZE_IN_MB,
            "video_files_size_in_mb": lr.VIDEO_FILES_SIZE_IN_MB,
            "fps": fps,
            "splits": split_ranges,
            "data_path": lr.DATA_PATH,
            "video_path": None,
            "features": features,
        }
        xembody_meta = {
            "source": f"xdemo/{config}",
            "source_version": source.name,
            "source_dir": str(source),
            "export_format": fmt,
            **({} if with_final else {"terminal_steps": lr.TERMINAL_PATH}),
            "pooled": pooled,
            "split": split,
            "splits": {
                name: [i for i, e in enumerate(episodes) if e["split"] == name] for name in splits
            },
            "split_views": _view_episodes(builder, meta, episodes),
            "xdemo_metadata": _jsonable(meta),
        }
        _write_episodes(tmp / lr.EPISODES_PATH.format(chunk_index=0, file_index=0), rows)
        if not with_final:
            lr.write_table(tmp / lr.TERMINAL_PATH, _terminal_table(features, terminal))
        lr.write_tasks(tmp / lr.TASKS_PATH, tasks)
        lr.write_json(tmp / lr.STATS_PATH, stats_all)
        lr.write_json(tmp / lr.XEMBODY_META_PATH, xembody_meta)
        lr.write_json(tmp / lr.INFO_PATH, info_json)
        card = source / EMBODIMENT_CARD
        if card.exists():  # the build's embodiment card, as it is
            shutil.copy2(card, tmp / lr.EMBODIMENT_PATH)
        target.parent.mkdir(parents=True, exist_ok=True)
        replace_directory(tmp, target)  # the old export stays whole until the swap
    finally:
        writer.close()
        shutil.rmtree(tmp, ignore_errors=True)
    size = sum(p.stat().st_size for p in target.rglob("*") if p.is_file())
    return ExportSummary(
        root=target,
        config=config,
        num_episodes=len(episodes),
        num_frames=index,
        num_tasks=len(tasks),
        fps=fps,
        cameras=tuple(f"observation.images.{c}" for c in cameras),
        num_bytes=size,
        seconds=time.perf_counter() - start,
        split=split,
        export_format=fmt,
    )


def _frame_columns(
    ep: dict[str, Any], episode_index: int, first: int, tasks: list[str], fps: int,
    raw_dim: int, obj_dim: int, pooled: bool,
) -> dict[str, Any]:  # fmt: skip
    """The numeric columns of one episode's ``T`` steps (see the module docstring for the
    features); :func:`_split_terminal` makes the ``T - 1`` frames of them."""
    steps = ep["steps"]
    obs = steps["observation"]
    T = int(steps["action"].shape[0])
    frame_index = np.arange(T, dtype=np.int64)
    columns: dict[str, Any] = {
        "observation.state": obs["state"].astype(np.float32),
        "observation.joint_state": obs["joint_state"].astype(np.float32),
    }
    if pooled:
        columns[JOINT_MASK] = obs["joint_state_mask"].astype(bool)
    if obj_dim:
        columns[ENV_STATE] = _pad(obs["object_state"][:, : ep["obj_dim"]], obj_dim)
    columns.update({
        "action": steps["action"].astype(np.float32),
        "raw_action": _pad(steps["raw_action"][:, : ep["raw_dim"]], raw_dim),
        "next.reward": steps["reward"].astype(np.float32),
        "next.done": frame_index == T - 1,
        "is_terminal": steps["is_terminal"].astype(bool),
        "timestamp": (frame_index / fps).astype(np.float32),
        "frame_index": frame_index,
        "episode_index": np.full(T, episode_index, dtype=np.int64),
        "index": np.arange(first, first + T, dtype=np.int64),
        "task_index": np.full(T, tasks.index(ep["instruction"]), dtype=np.int64),
    })  # fmt: skip
    return columns


def _split_terminal(steps: dict[str, Any], where: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(frames, terminal)`` of one episode's step columns: frames ``0 .. T-2``, and step
    ``T-1`` as one-row columns (no ``index``: it is not a frame) plus ``LAST_FRAME_REWARD``.

    The last frame takes the episode's ending: ``next.done`` true, the terminal step's
    ``is_terminal``, and its ``next.reward`` plus the terminal step's
    (:mod:`xembody.interchange.lerobot_format`, "Terminal steps").
    """
    T = len(steps["frame_index"])
    if T < 2:
        raise DatasetError(
            f"{where}: {T} step; a LeRobot episode needs at least one frame with an action, so "
            "at least 2 steps"
        )
    frames = {k: v[:-1] for k, v in steps.items()}
    terminal = {k: v[-1:] for k, v in steps.items() if k != "index"}
    reward = np.array(frames["next.reward"], dtype=np.float32)
    terminal[lr.LAST_FRAME_REWARD] = reward[-1:].copy()
    reward[-1] += terminal["next.reward"][0]
    done = np.array(frames["next.done"], dtype=bool)
    done[-1] = True
    ended = np.array(frames["is_terminal"], dtype=bool)
    ended[-1] = bool(terminal["is_terminal"][0])
    frames.update({"next.reward": reward, "next.done": done, "is_terminal": ended})
    return frames, terminal


def _terminal_table(features: dict[str, dict[str, Any]], terminal: list[dict[str, Any]]) -> Any:
    """The ``meta/xembody_terminal.parquet`` table: one row per episode, in episode order."""
    specs = {k: v for k, v in features.items() if k != "index"}
    specs[lr.LAST_FRAME_REWARD] = {"dtype": "float32", "shape": [1], "names": None}
    columns: dict[str, Any] = {}
    for name, spec in specs.items():
        parts = [t[name] for t in terminal]
        if spec["dtype"] in ("image", "video"):
            columns[name] = [cell for part in parts for cell in part]
        else:
            columns[name] = np.concatenate([np.asarray(p) for p in parts])
    return lr.frames_table(specs, columns)


def _real_columns(ep: dict[str, Any], T: int, raw_dim: int, obj_dim: int) -> dict[str, np.ndarray]:
    """``{feature: (T, D) bool}``: the entries that are data, not zero padding."""
    dof = int(ep["episode_metadata"]["dof"])
    joint_dim = int(ep["steps"]["observation"]["joint_state"].shape[1])
    out = {
        "observation.joint_state": np.tile(np.arange(joint_dim) < dof, (T, 1)),
        "raw_action": np.tile(np.arange(raw_dim) < ep["raw_dim"], (T, 1)),
    }
    if obj_dim:
        out[ENV_STATE] = np.tile(np.arange(obj_dim) < ep["obj_dim"], (T, 1))
    return out


def _view_episodes(
    builder: Any, meta: dict[str, Any], episodes: list[dict[str, Any]]
) -> dict[str, list[int]]:
    """Episode indices of the xdemo split views (``mini``, ``test_<robot>``; metadata
    ``split_views``: ``{"split": <TFDS split string>[, "embodiment": <filter>]}``)."""
    import tensorflow_datasets as tfds

    index = {_text(e["episode_metadata"]["episode_id"]): i for i, e in enumerate(episodes)}
    skip = {"steps": tfds.decode.SkipDecoding()}
    out: dict[str, list[int]] = {}
    for view, spec in dict(meta.get("split_views") or {}).items():
        if not isinstance(spec, dict) or not isinstance(spec.get("split"), str):
            continue
        ds = builder.as_dataset(split=spec["split"], decoders=skip, shuffle_files=False)
        robot = spec.get("embodiment")
        found = [
            index.get(_text(m["episode_id"]))
            for m in tfds.as_numpy(ds.map(lambda e: e["episode_metadata"]))
            if robot is None or _text(m["embodiment"]) == robot
        ]
        if any(i is not None for i in found) or not found:
            out[view] = sorted(i for i in found if i is not None)  # the exported episodes only
    return out


def _episode_row(
    ep: dict[str, Any], episode_index: int, first: int, T: int, chunk: int, file: int,
    columns: dict[str, Any], features: dict[str, dict[str, Any]],
) -> dict[str, Any]:  # fmt: skip
    """One row of ``meta/episodes``: LeRobot's columns, per-episode stats, ``xembody/...``."""
    info = ep["episode_metadata"]
    row: dict[str, Any] = {
        "episode_index": episode_index,
        "tasks": [ep["instruction"]],
        "length": T,
        "data/chunk_index": chunk,
        "data/file_index": file,
        "dataset_from_index": first,
        "dataset_to_index": first + T,
        "meta/episodes/chunk_index": 0,
        "meta/episodes/file_index": 0,
        "xembody/embodiment": _text(info["embodiment"]),
        "xembody/task": _text(info["task"]),
        "xembody/episode_id": _text(info["episode_id"]),
        "xembody/session_id": _text(info["session_id"]),
        "xembody/success": bool(info["success"]),
        "xembody/terminated": bool(info["terminated"]),
        "xembody/split": ep["split"],
        "xembody/dof": int(info["dof"]),
        "xembody/raw_action_dim": int(ep["raw_dim"]),
        "xembody/object_state_dim": int(ep["obj_dim"]),
        "xembody/start": _text(info.get("start", b"native")),
        "xembody/has_image": bool(info["has_image"]),
        "xembody/has_wrist_image": bool(info["has_wrist_image"]),
        "xembody/has_joint_state": bool(info.get("has_joint_state", True)),
        "xembody/file_path": _text(info["file_path"]),
    }
    for name, values in columns.items():
        if features[name]["dtype"] in ("float32", "float64", "int64"):
            for stat, value in lr.feature_stats(np.asarray(values).reshape(T, -1)).items():
                row[f"stats/{name}/{stat}"] = value
    return row


def _rate(episodes: list[dict[str, Any]]) -> int:
    """The one control rate (Hz, integer) of the exported episodes, from their timestamps."""
    rates = set()
    for ep in episodes:
        t = np.asarray(ep["steps"]["observation"]["timestamp"], dtype=np.float64)
        if t.shape[0] > 1:
            rates.add(round(1.0 / float(np.median(np.diff(t))), 6))
    if not rates:
        return 20
    # float32 timestamps: 20 Hz reads as 19.999997; one part in 1e4 is a float32 reading error
    if max(rates) - min(rates) > 1e-4 * max(rates):
        raise DatasetError(
            f"xdemo: episodes at different rates {sorted(rates)} Hz; LeRobot needs one fps"
        )
    rate = float(np.median(sorted(rates)))
    if abs(rate - round(rate)) > 1e-4 * rate:
        raise DatasetError(f"xdemo: rate {rate} Hz is not an integer; LeRobot needs an integer fps")
    return round(rate)


def _joint_names(config: str, joint_dim: int, pooled: bool) -> list[str]:
    """Registry joint names of a per-robot config (if it still matches), else ``joint_<i>``."""
    from xembody.errors import XEmbodyError
    from xembody.robots.registry import load_registry

    if not pooled:
        try:
            registry = load_registry()
        except XEmbodyError:  # names are a convenience; the data do not depend on them
            registry = None
        if (
            registry is not None
            and config in registry.entries
            and registry[config].dof == joint_dim
        ):
            return list(registry[config].joint_names)
    return [f"joint_{i}" for i in range(joint_dim)]


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    return value


def _write_episodes(path: Path, rows: list[dict[str, Any]]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = list(rows[0])
    table = pa.table({name: [row.get(name) for row in rows] for name in names})
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path, compression="snappy")


__all__ = ["ExportSummary", "export_lerobot"]
