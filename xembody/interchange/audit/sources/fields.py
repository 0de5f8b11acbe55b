"""Which of a source's fields are the state, the action, the joints and the timestamps.

Fields are found by name (the last part of the field's path, lower case) and shape; each role
can be named instead (``--state-key``, ``--action-key``, ``--joints-key``, ``--timestamp-key``:
one field, or several separated by commas, concatenated in that order; ``KEY[a:b]`` takes
columns ``a`` to ``b - 1`` of a field, as in ``robot_state[6:14]``):

- **action**: ``action`` / ``actions``; a dict of tensors (``action/world_vector``,
  ``action/rotation_delta``, ``action/gripper_closedness_action``: fractal's layout) is read as
  its translation-like, then rotation-like, then gripper-like parts; other parts (``terminate``,
  a mobile base) are left out and listed.
- **state**: ``state`` / ``proprio`` / ``eef_state``; else the end-effector pose fields (names with
  ``eef``, ``ee_``, ``tcp``, ``cartesian``, ``pose``: positions first, then rotations), then the
  gripper state (``gripper`` fields that are not joints; else the gripper joints).
- **joints**: ``joint_state`` / ``joint_positions`` / ``joint_pos`` / ``qpos`` (not velocities or
  gripper joints); with ``--robot``, a ``state`` field whose column names are the robot's joints.
- **gripper joints**: ``gripper`` fields with ``qpos`` or ``joint`` in the name.
- **timestamps**: ``timestamp`` / ``timestamps`` / ``time``.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from xembody.errors import ConfigError, DatasetError, RecordingError, closest
from xembody.interchange.audit.data import AuditEpisode
from xembody.interchange.audit.sources import RawSource

if TYPE_CHECKING:
    from xembody.robots.config import RobotConfig

ROLES: tuple[str, ...] = ("state", "action", "joints", "gripper_joints", "timestamps")
_FLAGS = {
    "state": "--state-key",
    "action": "--action-key",
    "joints": "--joints-key",
    "timestamps": "--timestamp-key",
}
_ACTION = ("action", "actions")
_STATE = ("state", "proprio", "eef_state", "ee_state", "robot_state", "tcp_state")
_JOINTS = (
    "joint_state", "joint_states", "joint_positions", "joint_position", "joint_pos", "qpos",
    "robot0_joint_pos", "joints",
)  # fmt: skip
_TIME = ("timestamp", "timestamps", "time")
_POSE_WORDS = ("eef", "ee_", "tcp", "cartesian", "pose")
_POSITION_WORDS = ("pos", "xyz", "translation", "world_vector", "cartesian_position", "pose")
_ROTATION_WORDS = ("quat", "orient", "rot", "euler", "rpy", "axis_angle", "angle")
_IGNORED_ACTION_WORDS = ("terminate", "base", "mobile", "torso", "head")


def leaf(key: str) -> str:
    """The last part of a field's path, lower case (``observation/eef_pos`` -> ``eef_pos``,
    ``observation.state`` -> ``state``)."""
    return key.replace(".", "/").rsplit("/", 1)[-1].lower()


@dataclass(frozen=True)
class FieldMap:
    """The fields of each role (``keys[role]``, in concatenation order) and the fields left out."""

    keys: Mapping[str, tuple[str, ...]]
    ignored: tuple[str, ...] = ()

    def columns(self, source: RawSource) -> dict[str, tuple[str, ...]]:
        """Per role, the source field (and column) of every column (``observation/state[3]``)."""
        out: dict[str, tuple[str, ...]] = {}
        for role, keys in self.keys.items():
            if role == "timestamps" or not keys:
                continue
            cols: list[str] = []
            for named in keys:
                key, columns = split_key(named)
                width = int(np.prod(source.fields.get(key, (1,)) or (1,)))
                names = source.names.get(key, ())
                cols += [
                    f"{key}.{names[i]}" if len(names) == width else f"{key}[{i}]"
                    for i in range(width)
                ][columns]
            out[role] = tuple(cols)
        return out


def _split(value: str | Sequence[str] | None) -> tuple[str, ...] | None:
    if value is None:
        return None
    parts = value.split(",") if isinstance(value, str) else list(value)
    return tuple(p.strip() for p in parts if p.strip())


_SLICE = re.compile(r"^(?P<key>.+)\[(?P<a>\d*):(?P<b>\d*)\]$")


def split_key(key: str) -> tuple[str, slice]:
    """``observation/robot_state[6:14]`` -> (``observation/robot_state``, ``slice(6, 14)``)."""
    m = _SLICE.match(key)
    if m is None:
        return key, slice(None)
    a, b = m.group("a"), m.group("b")
    return m.group("key"), slice(int(a) if a else None, int(b) if b else None)


def _named(source: RawSource, role: str, keys: tuple[str, ...]) -> tuple[str, ...]:
    fields = list(source.fields)
    for named in keys:
        key, _ = split_key(named)
        if key not in source.fields:
            raise ConfigError(
                f"{_FLAGS.get(role, role)} {key!r}: no field named {key!r} in {source.path} "
                f"(fields: {', '.join(fields)}){closest(key, fields)}"
            )
    return keys


def resolve(
    source: RawSource,
    *,
    state_key: str | Sequence[str] | None = None,
    action_key: str | Sequence[str] | None = None,
    joints_key: str | Sequence[str] | None = None,
    timestamp_key: str | None = None,
    robot: RobotConfig | None = None,
) -> FieldMap:
    """The :class:`FieldMap` of ``source`` (module docstring); an override that names no field
    raises :class:`ConfigError` naming the flag and the field."""
    fields = source.fields
    vectors = [k for k, shape in fields.items() if len(shape) <= 1]
    by_leaf: dict[str, list[str]] = {}
    for k in vectors:
        by_leaf.setdefault(leaf(k), []).append(k)
    ignored: list[str] = []

    # action
    named = _split(action_key)
    if named is not None:
        action = _named(source, "action", named)
    else:
        action = tuple(k for k in vectors if leaf(k) in _ACTION and k.count("/") <= 1
                       and not leaf(k).startswith("raw"))[:1]  # fmt: skip
        if not action:
            parts = [k for k in vectors if k.replace(".", "/").split("/")[0] in _ACTION]
            trans = [k for k in parts if any(w in leaf(k) for w in _POSITION_WORDS)]
            rot = [
                k for k in parts if k not in trans and any(w in leaf(k) for w in _ROTATION_WORDS)
            ]
            grip = [k for k in parts if k not in trans + rot and "gripper" in leaf(k)]
            keep = [k for k in trans + rot + grip
                    if not any(w in leaf(k) for w in _IGNORED_ACTION_WORDS)]  # fmt: skip
            ignored += [k for k in parts if k not in keep]
            action = tuple(keep)
    if not action:
        raise DatasetError(
            f"{source.path}, field 'action': no action field found (looked for "
            f"{', '.join(_ACTION)} or action/<parts>; fields: {', '.join(fields)}); name it with "
            "--action-key"
        )

    # timestamps
    named = _split(timestamp_key)
    if named is not None:
        times: tuple[str, ...] = _named(source, "timestamps", named[:1])
    else:
        times = tuple(k for k in vectors if leaf(k) in _TIME)[:1]

    # joints and gripper joints
    gripper_joints = tuple(
        k for k in vectors if "gripper" in leaf(k) and ("qpos" in leaf(k) or "joint" in leaf(k))
        and "vel" not in leaf(k)
    )[:1]  # fmt: skip
    named = _split(joints_key)
    state_as_joints = False
    if named is not None:
        joints = _named(source, "joints", named)
    else:
        joints = tuple(k for k in vectors if leaf(k) in _JOINTS and "vel" not in leaf(k)
                       and k not in gripper_joints)[:1]  # fmt: skip
        if not joints and robot is not None:
            for k in vectors:
                names = [n.removesuffix(".pos") for n in source.names.get(k, ())]
                if names and set(robot.joint_names) <= set(names):
                    joints, state_as_joints = (k,), True
                    break

    # state
    named = _split(state_key)
    if named is not None:
        state = _named(source, "state", named)
    else:
        state = tuple(
            k for k in vectors if leaf(k) in _STATE and k not in action and k not in joints
        )[:1]  # fmt: skip
        if not state:
            pose = [k for k in vectors if any(w in leaf(k) for w in _POSE_WORDS)
                    and k not in joints and k not in action and "vel" not in leaf(k)]  # fmt: skip
            pos = [k for k in pose if not any(w in leaf(k) for w in _ROTATION_WORDS)]
            rot = [k for k in pose if k not in pos]
            grip = [k for k in vectors if "gripper" in leaf(k) and k not in gripper_joints
                    and k not in action and "vel" not in leaf(k)]  # fmt: skip
            if (pos or rot) and not grip:
                grip = list(gripper_joints)
            state = tuple(pos + rot + grip) if (pos or rot) else ()
    del state_as_joints
    return FieldMap(
        {
            "state": state,
            "action": action,
            "joints": joints,
            "gripper_joints": gripper_joints,
            "timestamps": times,
        },
        tuple(ignored),
    )


def _stack(where: str, arrays: Mapping[str, np.ndarray], keys: Sequence[str]) -> np.ndarray | None:
    if not keys:
        return None
    parts = []
    for named in keys:
        key, columns = split_key(named)
        if key not in arrays:
            raise RecordingError(f"{where}, field {key!r}: missing in this episode")
        parts.append(arrays[key][:, columns])
    steps = {p.shape[0] for p in parts}
    if len(steps) > 1:
        raise RecordingError(
            f"{where}, fields {list(keys)}: different numbers of steps {sorted(steps)}"
        )
    return np.concatenate(parts, axis=1)


def episodes(source: RawSource, fields: FieldMap) -> Iterator[AuditEpisode]:
    """Every episode of ``source`` as an :class:`AuditEpisode` of the mapped fields."""
    k = fields.keys
    for where, arrays in source.read():
        times = _stack(where, arrays, k["timestamps"])
        yield AuditEpisode(
            where=where,
            action=_stack(where, arrays, k["action"]),  # type: ignore[arg-type]
            state=_stack(where, arrays, k["state"]),
            joints=_stack(where, arrays, k["joints"]),
            gripper_joints=_stack(where, arrays, k["gripper_joints"]),
            timestamps=None if times is None else times[:, 0],
        )


__all__ = ["ROLES", "FieldMap", "episodes", "leaf", "resolve", "split_key"]
