"""Reader for LeRobotDataset v3 directories (``meta/info.json``, ``data/chunk-*/file-*.parquet``).

Features used, by name (``info.json`` ``features``):

- joints: ``observation.joint_state`` if present (xembody exports), else ``observation.state``;
  its ``names`` (a list, or ``{"motors": [...]}``) name the columns; names ending in ``.pos`` also
  match without it. A per-robot xembody export names its registry joints; a pooled (``all``)
  export is read for the one ``--robot``: its episodes only, first DoF columns, registry order.
- gripper: a joint column named like a registry gripper joint, else a ``gripper_width`` column of
  ``observation.state`` (metres; xembody exports); commanded opening: the ``gripper`` column of
  ``action`` when the dataset is an xembody export (its action is the common action).
- ``raw_action`` (xembody exports; cut to each episode's ``xembody/raw_action_dim``), else
  ``action``: kept as ``raw_action``.
- ``next.reward`` -> reward; ``observation.environment_state`` (``observation.object_state`` in
  exports before xdemo 2.0.0) -> object state (cut to ``xembody/object_state_dim``).
- ``image`` features (PNG/JPEG bytes in the parquet) -> cameras named after the key's last part
  (``observation.images.wrist_image`` -> ``wrist_image``); an xembody export's all-zero stand-ins
  (``xembody/has_image`` false) are dropped. ``video`` features are decoded with OpenCV when it is
  installed (frames at ``from_timestamp + frame_index / fps`` of the episode's mp4).
- times: ``timestamp``; rate ``fps``. Task text: the episode's first task (-> instruction).
  xembody exports also restore the task name, session, success and terminated flags.
- an xembody export's terminal steps (export format 2: ``meta/xembody_terminal.parquet``, the
  observation after each episode's last frame) are put back
  (:func:`~xembody.interchange.lerobot_format.restore_terminal_steps`), so each episode has the
  steps of the ``xdemo`` episode it was exported from; format 1 exports and LeRobot datasets
  xembody did not write are read as they are.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from xembody.errors import DatasetError, RecordingError
from xembody.interchange import lerobot_format as lr
from xembody.interchange.ingest.rejected import REJECTING_ERRORS, Rejected
from xembody.interchange.source import SourceEpisode
from xembody.robots.config import RobotConfig

#: Object poses: LeRobot's environment state (xembody exports >= 2.0.0), the older name.
OBJECT_KEYS: tuple[str, ...] = ("observation.environment_state", "observation.object_state")


def _names(spec: dict[str, Any]) -> list[str] | None:
    names = spec.get("names")
    if isinstance(names, dict):
        names = next(iter(names.values()), None) if len(names) == 1 else None
    if isinstance(names, list) and all(isinstance(n, str) for n in names):
        return [n.removesuffix(".pos") for n in names]
    return None


def _key_number(key: str, prefix: str) -> int | None:
    """``k`` of a key whose last part is ``<prefix>k`` (``.../session_3`` -> 3), else None."""
    tail = key.rsplit("/", 1)[-1]
    if tail.startswith(prefix) and tail[len(prefix) :].isdigit():
        return int(tail[len(prefix) :])
    return None


class _VideoFrames:
    """Frames of ``videos/<key>/chunk-*/file-*.mp4`` files, decoded once per file (OpenCV)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self._cache: dict[Path, np.ndarray] = {}

    def frames(self, path: Path) -> np.ndarray:
        if path not in self._cache:
            try:
                import cv2
            except ImportError:
                raise DatasetError(
                    f"{path}: video features need OpenCV (cv2) to decode; it is not installed"
                ) from None
            capture = cv2.VideoCapture(str(path))
            frames = []
            ok, frame = capture.read()
            while ok:
                frames.append(frame[:, :, ::-1])
                ok, frame = capture.read()
            capture.release()
            if not frames:
                raise DatasetError(f"{path}: no frames could be decoded")
            self._cache = {path: np.stack(frames)}
        return self._cache[path]


def read_lerobot(root: Path, config: RobotConfig) -> Iterator[SourceEpisode | Rejected]:
    """Every episode of a LeRobot v3 dataset (those of ``config`` for a pooled xembody export).

    An episode that cannot be read is yielded as a :class:`Rejected`.
    """
    info = lr.read_info(root)
    features: dict[str, Any] = info["features"]
    fps = float(info["fps"])
    xembody_meta: dict[str, Any] = {}
    if (root / lr.XEMBODY_META_PATH).is_file():
        try:
            xembody_meta = json.loads((root / lr.XEMBODY_META_PATH).read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise DatasetError(f"{root / lr.XEMBODY_META_PATH}: invalid JSON ({exc})") from None
    ours = bool(xembody_meta)
    pooled = bool(xembody_meta.get("pooled", False))
    data = lr.read_parquet_dir(root, "data")
    episodes = lr.read_parquet_dir(root, lr.EPISODES_DIR).to_pylist()
    tasks = lr.read_tasks(root)
    for column in ("episode_index", "frame_index"):
        if column not in data.column_names:
            raise DatasetError(f"{root}/data: column {column!r} missing")
    data, restored = lr.restore_terminal_steps(root, data, episodes, xembody_meta)

    joint_key = "observation.joint_state" if "observation.joint_state" in features else (
        "observation.state"
    )  # fmt: skip
    if joint_key not in features:
        raise DatasetError(
            f"{root / lr.INFO_PATH}, field 'features': no joint positions (expected "
            f"'observation.joint_state' or 'observation.state'; found {sorted(features)})"
        )
    joint_names = None if pooled else _names(features[joint_key])
    state_names = _names(features.get("observation.state", {})) or []
    raw_key = "raw_action" if "raw_action" in features else (
        "action" if "action" in features else None
    )  # fmt: skip
    image_keys = [k for k, v in features.items() if v.get("dtype") == "image"]
    video_keys = [k for k, v in features.items() if v.get("dtype") == "video"]
    videos = _VideoFrames(root)

    episode_column = lr.column_array(data, "episode_index").astype(np.int64)
    order = np.argsort(episode_column, kind="stable")
    sorted_ids = episode_column[order]
    for row in sorted(episodes, key=lambda r: int(r["episode_index"])):
        index = int(row["episode_index"])
        where = f"{root}, episode {index}"
        if pooled and row.get("xembody/embodiment") != config.name:
            continue
        try:
            if ours and row.get("xembody/has_joint_state") is False:
                raise RecordingError(
                    f"{where}, field 'xembody/has_joint_state': an end-effector-only episode (its "
                    "observation.joint_state is zeros, not joints); ingest it with --card (the "
                    "export's embodiment card) instead"
                )
            lo, hi = np.searchsorted(sorted_ids, [index, index + 1])
            rows = order[lo:hi]
            if rows.size == 0:
                raise DatasetError(f"{where}: no frames in {root}/data")
            frame_index = lr.column_array(data, "frame_index", rows).astype(np.int64)
            rows = rows[np.argsort(frame_index, kind="stable")]
            length = row.get("length")
            if length is not None and int(length) + restored != rows.size:
                raise DatasetError(
                    f"{where}: meta/episodes says length {length}, data has "
                    f"{rows.size - restored} frames"
                )
            q = lr.column_array(data, joint_key, rows)
            if q.ndim == 1:
                q = q[:, None]
            names = joint_names
            if pooled:
                q = q[:, : config.dof]
                names = list(config.joint_names)
            gripper_width = None
            if "gripper_width" in state_names and joint_key != "observation.state":
                state = lr.column_array(data, "observation.state", rows)
                gripper_width = state[:, state_names.index("gripper_width")]
            command = None
            if ours and "action" in features:
                action_names = _names(features["action"]) or []
                if "gripper" in action_names:
                    action = lr.column_array(data, "action", rows)
                    command = action[:, action_names.index("gripper")]
            actions = None
            if raw_key is not None:
                actions = lr.column_array(data, raw_key, rows)
                if actions.ndim == 1:
                    actions = actions[:, None]
                if ours and "xembody/raw_action_dim" in row:
                    actions = actions[:, : int(row["xembody/raw_action_dim"])]
            objects = None
            object_key = next((k for k in OBJECT_KEYS if k in features), None)
            if object_key is not None:
                objects = lr.column_array(data, object_key, rows)
                if ours and "xembody/object_state_dim" in row:
                    objects = objects[:, : int(row["xembody/object_state_dim"])]
            reward = (
                lr.column_array(data, "next.reward", rows) if "next.reward" in features else None
            )
            images: dict[str, np.ndarray] = {}
            for key in image_keys:
                camera = key.rsplit(".", 1)[-1]
                if ours and row.get(f"xembody/has_{camera}") is False:
                    continue
                cells = data.column(key).take(rows).to_pylist()
                images[camera] = np.stack(
                    [lr.decode_image(c["bytes"], f"{where}, {key}") for c in cells]
                )
            for key in video_keys:
                images[key.rsplit(".", 1)[-1]] = _video(
                    root, info, row, key, rows.size, fps, videos
                )
            task_list = row.get("tasks") or []
            if not task_list and "task_index" in data.column_names:
                first = int(lr.column_array(data, "task_index", rows[:1])[0])
                task_list = [tasks.get(first, "")]
            session_id = str(row.get("xembody/session_id", ""))
            final_q = final_width = final_objects = None
            if ours and row.get(lr.FINAL_JOINT_STATE) is not None:  # export format 3
                final_q = np.asarray(row[lr.FINAL_JOINT_STATE], dtype=np.float64)
                final_q = final_q[: config.dof] if pooled else final_q
                if gripper_width is not None and row.get(lr.FINAL_STATE) is not None:
                    final_width = float(np.asarray(row[lr.FINAL_STATE], dtype=np.float64)[7])
                if objects is not None and row.get(lr.FINAL_OBJECT_STATE) is not None:
                    final_objects = np.asarray(row[lr.FINAL_OBJECT_STATE], dtype=np.float64)
            episode = SourceEpisode(
                where=where,
                joint_positions=q,
                joint_names=None if names is None else tuple(names),
                timestamps=_times(data, rows, fps),
                fps=fps,
                gripper_width=gripper_width,
                gripper_command=command,
                final_joint_positions=final_q,
                final_gripper_width=final_width,
                final_object_state=final_objects,
                actions=actions,
                reward=reward,
                object_state=objects,
                images=images,
                success=row.get("xembody/success"),
                terminated=row.get("xembody/terminated"),
                task=row.get("xembody/task"),
                instruction=str(task_list[0]) if task_list else None,
                session=_key_number(session_id, "session_"),
                episode_id=_key_number(str(row.get("xembody/episode_id", "")), "episode_"),
            )
        except REJECTING_ERRORS as exc:
            yield Rejected(root, f"episode {index}", exc)
            continue
        yield episode


def _times(data: Any, rows: np.ndarray, fps: float) -> np.ndarray | None:
    """Frame times in seconds, float64. LeRobot stores float32 ``frame_index / fps``: times that
    lie on that grid (within 1e-3 of a frame) are snapped to it exactly, undoing float32 rounding
    that would otherwise move zero-order holds at coinciding sample times."""
    if "timestamp" not in data.column_names:
        return None
    t = lr.column_array(data, "timestamp", rows).astype(np.float64)
    frames = np.rint(t * fps)
    if np.all(np.abs(t * fps - frames) <= 1e-3):
        return frames / fps
    return t


def _video(
    root: Path, info: dict[str, Any], row: dict[str, Any], key: str, length: int, fps: float,
    videos: _VideoFrames,
) -> np.ndarray:  # fmt: skip
    pattern = info.get("video_path") or lr.VIDEO_PATH
    chunk = int(row.get(f"videos/{key}/chunk_index", 0))
    file = int(row.get(f"videos/{key}/file_index", 0))
    path = root / pattern.format(video_key=key, chunk_index=chunk, file_index=file)
    if not path.is_file():
        raise DatasetError(f"{root}, episode {row['episode_index']}: video {path} not found")
    frames = videos.frames(path)
    first = round(float(row.get(f"videos/{key}/from_timestamp", 0.0)) * fps)
    if first + length > frames.shape[0]:
        raise RecordingError(
            f"{path}: episode {row['episode_index']} needs frames {first}..{first + length - 1}, "
            f"the video has {frames.shape[0]}"
        )
    return np.ascontiguousarray(frames[first : first + length])


__all__ = ["read_lerobot"]
