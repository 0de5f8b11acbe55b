"""Reader for robomimic-style HDF5 files (``data/demo_<N>/...``), as written by robomimic/robosuite.

Per demo group ``data/demo_<N>`` (read in ``N`` order):

- ``obs/robot0_joint_pos  (T, n)`` joint positions (required). Column names: the dataset
  attribute ``joint_names`` if present (also accepted on ``data`` or the file), else the robot's
  registry order (then ``n`` must equal its DoF).
- ``obs/robot0_joint_vel  (T, n)`` joint velocities (optional).
- ``obs/robot0_gripper_qpos  (T, G)`` gripper finger positions (optional).
- ``obs/<camera>_image  (T, H, W, 3) uint8``: cameras, named without ``_image``. robosuite renders
  in the OpenGL convention (row 0 = bottom), so frames are flipped upright by default.
- ``obs/object  (T, K)`` task object state (optional).
- ``actions  (T, A)``: kept as ``raw_action``; the last column is robosuite's gripper command
  (-1 open, +1 close), giving the commanded opening ``(1 - cmd) / 2``.
- ``rewards  (T,)``, ``dones  (T,)`` (optional; ``success`` = any reward > 0).
- rate: the ``data`` attribute ``env_args`` JSON's ``env_kwargs.control_freq`` if present, else
  ``--fps``.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from xembody.errors import RecordingError
from xembody.interchange.ingest.rejected import REJECTING_ERRORS, Rejected
from xembody.interchange.source import SourceEpisode

DEMO_PATTERN = re.compile(r"^demo_(\d+)$")


def _names(*holders: Any) -> tuple[str, ...] | None:
    for holder in holders:
        if "joint_names" in holder.attrs:
            return tuple(
                n.decode() if isinstance(n, bytes) else str(n) for n in holder.attrs["joint_names"]
            )
    return None


def control_freq(data: Any) -> float | None:
    """The rate of a robomimic ``data`` group: its ``env_args`` JSON's ``control_freq`` (or None)."""
    raw = data.attrs.get("env_args")
    if raw is None:
        return None
    try:
        env_args = json.loads(raw.decode() if isinstance(raw, bytes) else str(raw))
        return float(env_args["env_kwargs"]["control_freq"])
    except (ValueError, KeyError, TypeError):
        return None


def read_robomimic(path: Path, *, flip_images: bool = True) -> Iterator[SourceEpisode | Rejected]:
    """Every demo of one robomimic HDF5 file as a :class:`SourceEpisode` (or :class:`Rejected`)."""
    import h5py

    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise RecordingError(f"{path}: cannot open as HDF5 ({exc})") from None
    with f:
        if "data" not in f:
            raise RecordingError(
                f"{path}: not a robomimic file (no 'data' group; found {sorted(f)})"
            )
        data = f["data"]
        demos = sorted((int(m.group(1)), name) for name in data if (m := DEMO_PATTERN.match(name)))
        if not demos:
            raise RecordingError(f"{path}, group 'data': no demo_<N> groups (found {sorted(data)})")
        fps = control_freq(data)
        for number, name in demos:
            try:
                episode = _demo(f, path, name, number, fps, flip_images)
            except REJECTING_ERRORS as exc:
                yield Rejected(path, f"data/{name}", exc)
                continue
            yield episode


def _demo(
    f: Any, path: Path, name: str, number: int, fps: float | None, flip_images: bool
) -> SourceEpisode:
    from xembody.normalize.gripper import robosuite_command_to_opening

    data = f["data"]
    group = data[name]
    where = f"{path}, data/{name}"
    if "obs" not in group or "robot0_joint_pos" not in group["obs"]:
        raise RecordingError(
            f"{where}, field 'obs/robot0_joint_pos': missing (robomimic joint positions "
            "are required)"
        )
    obs = group["obs"]
    joints = obs["robot0_joint_pos"]
    images = {}
    for key in sorted(obs):
        if key.endswith("_image"):
            frames = np.asarray(obs[key][()])
            images[key[: -len("_image")]] = frames[:, ::-1] if flip_images else frames
    actions = group["actions"][()] if "actions" in group else None
    command = None
    if actions is not None and actions.ndim == 2 and actions.shape[1] >= 1:
        command = robosuite_command_to_opening(actions[:, -1])
    return SourceEpisode(
        where=where,
        joint_positions=joints[()],
        joint_names=_names(joints, data, f),
        fps=fps,
        joint_velocities=obs["robot0_joint_vel"][()] if "robot0_joint_vel" in obs else None,
        gripper_qpos=obs["robot0_gripper_qpos"][()] if "robot0_gripper_qpos" in obs else None,
        gripper_command=command,
        actions=actions,
        reward=group["rewards"][()] if "rewards" in group else None,
        object_state=obs["object"][()] if "object" in obs else None,
        images=images,
        episode_id=number,
    )


__all__ = ["control_freq", "read_robomimic"]
