"""The convention vocabulary: how a dataset encodes its end-effector state and its actions.

A :class:`Conventions` names, for one dataset, every choice that the common representation of
docs/conventions.md fixes and that other datasets make differently: where the position, rotation
and gripper sit in the state vector and in what units and representation; what the action is
(end-effector delta or absolute, joint delta, absolute or velocity), when it is reached (the lag),
its translation units and scaling, its rotation representation, units, scaling and delta frame,
its gripper dimension, polarity, range and mode; the data's base and end-effector frames against
the robot's canonical ones; the control rate.

Any field may be :class:`Undetermined` with a reason (``xembody audit`` says so when the data
cannot tell). The two directions of the vocabulary:

- :func:`to_foreign`: a :class:`CommonEpisode` (canonical TCP poses, finger gap, commanded opening,
  joints) -> a :class:`ForeignEpisode` (state and action arrays in these conventions); it writes
  test variants and replicas of public datasets.
- :func:`to_common`: the inverse, what ``ingest --card`` applies. A field it needs that is
  undetermined is refused with the field's dotted name (:class:`~xembody.errors.ConfigError`).

Scalings are ``stored = (value - offset) / scale`` per dimension, with ``value`` in the block's
unit. Gripper values are linear in the opening ``o`` (the state's ``o = width / 0.08 m``, the
action's commanded opening): ``value = closed + (open - closed) * o`` where ``range = (lo, hi)``
and the polarity says which end is open. All rotations go through
:mod:`xembody.normalize.rotations`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, TypeAlias, TypeVar

import numpy as np

from xembody.errors import ConfigError, RecordingError
from xembody.normalize.gripper import OPENING_SCALE_M
from xembody.normalize.rotations import (
    ANGLE_UNITS,
    ROTATION_SIZES,
    decode_rotation,
    encode_rotation,
    has_angles,
    hemisphere_quat_xyzw,
)
from xembody.robots.transforms import IDENTITY, Transform

#: Action kinds: what the action vector commands.
ACTION_KINDS: tuple[str, ...] = (
    "ee_delta",
    "ee_absolute",
    "joint_delta",
    "joint_absolute",
    "joint_velocity",
)
#: The frame of an end-effector delta: ``base`` (``p[t+1] - p[t]``, ``R[t+1] R[t]^T``) or ``tool``
#: (``R[t]^T (p[t+1] - p[t])``, ``R[t]^T R[t+1]``).
DELTA_FRAMES: tuple[str, ...] = ("base", "tool")
LENGTH_UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001}
#: How a block's scaling came about (descriptive: the transform is the affine map either way).
NORMALIZATIONS: tuple[str, ...] = ("none", "fixed", "mean_std", "bounds")
GRIPPER_MODES: tuple[str, ...] = ("absolute", "delta", "toggle")
#: ``open_high``: the larger end of the range is open (xembody: 1 = open); ``closed_high``.
POLARITIES: tuple[str, ...] = ("open_high", "closed_high")
#: Quaternion sign rules of a state: xembody's hemisphere rule (q . q_ref >= 0), ``w >= 0``, or
#: continuous along the episode (starting in the hemisphere).
QUAT_SIGNS: tuple[str, ...] = ("hemisphere", "w_nonneg", "continuous")


@dataclass(frozen=True)
class Undetermined:
    """A convention the data cannot tell (or a card leaves open), with the reason."""

    reason: str

    def __post_init__(self) -> None:
        if not isinstance(self.reason, str) or not self.reason:
            raise ConfigError(f"undetermined: expected a reason, found {self.reason!r}")


T = TypeVar("T")
Maybe: TypeAlias = T | Undetermined


def is_determined(value: object) -> bool:
    return not isinstance(value, Undetermined)


@dataclass(frozen=True)
class Scaling:
    """``stored = (value - offset) / scale`` per dimension (``value`` in the block's unit)."""

    scale: tuple[float, ...] = (1.0, 1.0, 1.0)
    offset: tuple[float, ...] = (0.0, 0.0, 0.0)
    normalization: str = "none"

    def __post_init__(self) -> None:
        scale = tuple(float(v) for v in self.scale)
        offset = tuple(float(v) for v in self.offset)
        if len(scale) != len(offset) or not scale:
            raise ConfigError(
                f"scaling: expected scale and offset of one length, found {len(scale)} and "
                f"{len(offset)}"
            )
        if not all(math.isfinite(v) and v != 0 for v in scale):
            raise ConfigError(f"scaling.scale: expected finite non-zero numbers, found {scale}")
        if not all(math.isfinite(v) for v in offset):
            raise ConfigError(f"scaling.offset: expected finite numbers, found {offset}")
        _choice("scaling.normalization", self.normalization, NORMALIZATIONS)
        object.__setattr__(self, "scale", scale)
        object.__setattr__(self, "offset", offset)

    @classmethod
    def fixed(cls, scale: float, n: int = 3) -> Scaling:
        return cls((float(scale),) * n, (0.0,) * n, "none" if scale == 1.0 else "fixed")

    def apply(self, value: np.ndarray) -> np.ndarray:
        return (value - np.asarray(self.offset)) / np.asarray(self.scale)

    def invert(self, stored: np.ndarray) -> np.ndarray:
        return np.asarray(stored, np.float64) * np.asarray(self.scale) + np.asarray(self.offset)


@dataclass(frozen=True)
class GripperEncoding:
    """One gripper column: ``index`` (None: the vector has none), the value ``range = (lo, hi)``
    spanned from closed to open (opening 1.0), the ``polarity`` (which end is open) and the
    ``mode`` (``absolute``; an action may also be ``delta``: the change of the commanded opening
    times ``hi - lo``, or ``toggle``: ``hi - lo`` at each change of a binary command, else 0)."""

    index: Maybe[int | None] = None
    range: Maybe[tuple[float, float]] = (0.0, 1.0)
    polarity: Maybe[str] = "open_high"
    mode: Maybe[str] = "absolute"

    def __post_init__(self) -> None:
        if is_determined(self.index) and self.index is not None:
            _index("gripper.index", self.index)
        if is_determined(self.range):
            lo, hi = (float(v) for v in self.range)  # type: ignore[union-attr]
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ConfigError(f"gripper.range: expected finite lo < hi, found {self.range}")
            object.__setattr__(self, "range", (lo, hi))
        if is_determined(self.polarity):
            _choice("gripper.polarity", self.polarity, POLARITIES)
        if is_determined(self.mode):
            _choice("gripper.mode", self.mode, GRIPPER_MODES)

    def closed_open(self, where: str) -> tuple[float, float]:
        """``(value at closed, value at open)``; refuses an undetermined range or polarity."""
        lo, hi = _need(self.range, f"{where}.range")
        polarity = _need(self.polarity, f"{where}.polarity")
        return (lo, hi) if polarity == "open_high" else (hi, lo)


@dataclass(frozen=True)
class StateConventions:
    """The end-effector state vector of ``size`` columns.

    Position: 3 columns from ``position_index`` in ``position_unit``. Rotation:
    ``ROTATION_SIZES[rotation]`` columns from ``rotation_index`` (``rotation_unit`` for angles;
    ``quat_sign`` for quaternions). Gripper: ``gripper`` (its opening is ``width / 0.08 m``).
    Frames: a state pose is ``base @ T_canonical_tcp @ tcp``: ``base`` the canonical base frame in
    the data's frame, ``tcp`` the data's end-effector frame in the canonical TCP frame.
    """

    size: int = 8
    position_index: Maybe[int] = 0
    position_unit: Maybe[str] = "m"
    rotation_index: Maybe[int] = 3
    rotation: Maybe[str] = "quat_xyzw"
    rotation_unit: Maybe[str] = "rad"
    quat_sign: Maybe[str] = "hemisphere"
    gripper: GripperEncoding = field(
        default_factory=lambda: GripperEncoding(7, (0.0, OPENING_SCALE_M), "open_high")
    )
    base: Maybe[Transform] = IDENTITY
    tcp: Maybe[Transform] = IDENTITY

    def __post_init__(self) -> None:
        if not isinstance(self.size, int) or self.size < 0:
            raise ConfigError(f"state.size: expected an integer >= 0, found {self.size!r}")
        _block(self.position_index, 3, self.size, "state.position_index")
        if is_determined(self.position_unit):
            _choice("state.position_unit", self.position_unit, tuple(LENGTH_UNITS))
        if is_determined(self.rotation):
            _choice("state.rotation", self.rotation, tuple(ROTATION_SIZES))
            _block(self.rotation_index, ROTATION_SIZES[str(self.rotation)], self.size,
                   "state.rotation_index")  # fmt: skip
        if is_determined(self.rotation_unit):
            _choice("state.rotation_unit", self.rotation_unit, tuple(ANGLE_UNITS))
        if is_determined(self.quat_sign):
            _choice("state.quat_sign", self.quat_sign, QUAT_SIGNS)
        if self.gripper.mode != "absolute":
            raise ConfigError(f"state.gripper.mode: expected 'absolute', found {self.gripper.mode}")
        _column(self.gripper.index, self.size, "state.gripper.index")


@dataclass(frozen=True)
class ActionConventions:
    """The action vector of ``size`` columns.

    ``kind`` (:data:`ACTION_KINDS`); ``lag`` k: action ``t`` is reached at state ``t + k``
    (xembody: 1). End-effector kinds: translation, 3 columns from ``translation_index``, in
    ``translation_unit`` then ``translation_scaling``; rotation, ``ROTATION_SIZES[rotation]``
    columns from ``rotation_index``, angles in ``rotation_unit`` then ``rotation_scaling`` (3-value
    representations only); a delta's ``frame``. Joint kinds: ``dof`` columns from
    ``joints_index`` (rad or m; velocities per second). ``gripper``: the commanded opening.
    """

    size: int = 7
    kind: Maybe[str] = "ee_delta"
    lag: Maybe[int] = 1
    frame: Maybe[str] = "base"
    translation_index: Maybe[int] = 0
    translation_unit: Maybe[str] = "m"
    translation_scaling: Maybe[Scaling] = field(default_factory=Scaling)
    rotation_index: Maybe[int] = 3
    rotation: Maybe[str] = "euler_xyz_extrinsic"
    rotation_unit: Maybe[str] = "rad"
    rotation_scaling: Maybe[Scaling] = field(default_factory=Scaling)
    joints_index: Maybe[int] = 0
    gripper: GripperEncoding = field(default_factory=lambda: GripperEncoding(6))

    def __post_init__(self) -> None:
        if not isinstance(self.size, int) or self.size < 1:
            raise ConfigError(f"action.size: expected an integer >= 1, found {self.size!r}")
        if is_determined(self.kind):
            _choice("action.kind", self.kind, ACTION_KINDS)
        if is_determined(self.lag) and (not isinstance(self.lag, int) or self.lag < 0):
            raise ConfigError(f"action.lag: expected an integer >= 0, found {self.lag!r}")
        if is_determined(self.frame):
            _choice("action.frame", self.frame, DELTA_FRAMES)
        if self.is_ee:
            _block(self.translation_index, 3, self.size, "action.translation_index")
            if is_determined(self.rotation):
                _choice("action.rotation", self.rotation, tuple(ROTATION_SIZES))
                _block(self.rotation_index, ROTATION_SIZES[str(self.rotation)], self.size,
                       "action.rotation_index")  # fmt: skip
                scaling = self.rotation_scaling
                three = ROTATION_SIZES[str(self.rotation)] == 3
                if is_determined(scaling) and not three and scaling != Scaling():
                    raise ConfigError(
                        f"action.rotation_scaling: only 3-value representations are scaled, "
                        f"found {self.rotation!r} with {scaling}"
                    )
        if is_determined(self.translation_unit):
            _choice("action.translation_unit", self.translation_unit, tuple(LENGTH_UNITS))
        if is_determined(self.rotation_unit):
            _choice("action.rotation_unit", self.rotation_unit, tuple(ANGLE_UNITS))
        for name in ("translation_scaling", "rotation_scaling"):
            value = getattr(self, name)
            if is_determined(value) and (not isinstance(value, Scaling) or len(value.scale) != 3):
                raise ConfigError(f"action.{name}: expected a 3-dimension Scaling, found {value}")
        _column(self.gripper.index, self.size, "action.gripper.index")

    @property
    def is_ee(self) -> bool:
        return self.kind in ("ee_delta", "ee_absolute")


@dataclass(frozen=True)
class Conventions:
    """Everything :func:`to_common` needs to read a dataset, and :func:`to_foreign` to write one."""

    state: StateConventions = field(default_factory=StateConventions)
    action: ActionConventions = field(default_factory=ActionConventions)
    control_hz: Maybe[float] = 20.0

    def __post_init__(self) -> None:
        if is_determined(self.control_hz):
            hz = float(self.control_hz)  # type: ignore[arg-type]
            if not (math.isfinite(hz) and hz > 0):
                raise ConfigError(f"control_hz: expected a positive number, found {hz}")
            object.__setattr__(self, "control_hz", hz)

    @classmethod
    def common(cls) -> Conventions:
        """xembody's own state and *raw* common action (metres, radians, unscaled)."""
        return cls()

    @classmethod
    def xdemo(cls) -> Conventions:
        """xembody's state and the *stored* ``xdemo`` action (0.05 m and 0.5 rad = 1.0)."""
        return cls(
            action=ActionConventions(
                translation_scaling=Scaling.fixed(0.05), rotation_scaling=Scaling.fixed(0.5)
            )
        )

    def undetermined(self) -> dict[str, str]:
        """``{dotted field name: reason}`` of every undetermined field."""
        return {k: v.reason for k, v in _walk(self) if isinstance(v, Undetermined)}

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data: an undetermined field is ``{"undetermined": reason}``, a transform
        ``{"translation", "quaternion_xyzw"}``, a scaling ``{"scale", "offset", "normalization"}``."""
        return _to_data(self)  # type: ignore[no-any-return]

    @classmethod
    def from_dict(cls, data: Any) -> Conventions:
        """The inverse of :meth:`to_dict`; unknown keys are refused with their dotted name."""
        return _from_data(cls, data, "")  # type: ignore[no-any-return]


@dataclass(frozen=True, eq=False)
class CommonEpisode:
    """One episode in the common representation: ``poses  # (T, 4, 4)`` canonical TCP poses,
    ``gripper_width  # (T,)`` metres, ``gripper_open  # (T,)`` commanded opening of each step
    (1 = open), ``joints  # (T, dof)`` or None, ``timestamps  # (T,)`` seconds or None."""

    poses: np.ndarray
    gripper_width: np.ndarray | None
    gripper_open: np.ndarray | None
    joints: np.ndarray | None = None
    timestamps: np.ndarray | None = None

    @property
    def num_steps(self) -> int:
        return int(self.poses.shape[0])


@dataclass(frozen=True, eq=False)
class ForeignEpisode:
    """One episode as a foreign dataset holds it: ``state  # (T, S)`` (None: no end-effector
    state), ``action  # (T, A)``, ``joints  # (T, dof)`` or None, ``timestamps  # (T,)`` or None."""

    state: np.ndarray | None
    action: np.ndarray
    joints: np.ndarray | None = None
    timestamps: np.ndarray | None = None

    @property
    def num_steps(self) -> int:
        return int(self.action.shape[0])


# --- common -> foreign ---------------------------------------------------------------------------


def to_foreign(conventions: Conventions, episode: CommonEpisode) -> ForeignEpisode:
    """The episode's state and action arrays in ``conventions`` (every field determined)."""
    c = conventions
    poses = np.asarray(episode.poses, np.float64)
    steps = poses.shape[0]
    data_poses = _data_poses(c.state, poses)
    state = None
    if c.state.size:
        if episode.gripper_width is None and c.state.gripper.index is not None:
            raise ConfigError("state.gripper.index: the episode has no gripper width to write")
        state = _encode_state(c.state, data_poses, episode.gripper_width)
    a = c.action
    kind = _need(a.kind, "action.kind")
    lag = _need(a.lag, "action.lag")
    action = np.zeros((steps, a.size), dtype=np.float64)
    if kind in ("ee_delta", "ee_absolute"):
        trans, rot = _ee_blocks(a, kind, data_poses, lag)
        action[:, _need(a.translation_index, "action.translation_index") + np.arange(3)] = trans
        start = _need(a.rotation_index, "action.rotation_index")
        action[:, start : start + rot.shape[1]] = rot
    else:
        if episode.joints is None:
            raise ConfigError(f"action.kind: {kind!r} needs the episode's joints")
        q = np.asarray(episode.joints, np.float64)
        start = _need(a.joints_index, "action.joints_index")
        action[:, start : start + q.shape[1]] = _joint_block(kind, q, lag, episode.timestamps, c)
    if a.gripper.index is not None:
        if episode.gripper_open is None:
            raise ConfigError("action.gripper.index: the episode has no gripper command to write")
        g = np.asarray(episode.gripper_open, np.float64)[
            _motion_index(steps, lag).clip(0, steps - 1)
        ]
        action[:, _need(a.gripper.index, "action.gripper.index")] = _encode_gripper(a.gripper, g)
    return ForeignEpisode(state, action, episode.joints, episode.timestamps)


def _data_poses(state: StateConventions, poses: np.ndarray) -> np.ndarray:
    base = _need(state.base, "state.base").matrix
    tcp = _need(state.tcp, "state.tcp").matrix
    return base @ poses @ tcp


def _encode_state(s: StateConventions, data_poses: np.ndarray, width: Any) -> np.ndarray:
    steps = data_poses.shape[0]
    out = np.zeros((steps, s.size), dtype=np.float64)
    unit = LENGTH_UNITS[_need(s.position_unit, "state.position_unit")]
    start = _need(s.position_index, "state.position_index")
    out[:, start : start + 3] = data_poses[:, :3, 3] / unit
    rep = _need(s.rotation, "state.rotation")
    values = encode_rotation(data_poses[:, :3, :3], rep, _angle_unit(rep, s.rotation_unit, "state"))
    if rep.startswith("quat_"):
        values = _signed_quats(values, rep, _need(s.quat_sign, "state.quat_sign"))
    start = _need(s.rotation_index, "state.rotation_index")
    out[:, start : start + values.shape[1]] = values
    if s.gripper.index is not None:
        closed, opened = s.gripper.closed_open("state.gripper")
        opening = np.asarray(width, np.float64) / OPENING_SCALE_M
        out[:, _need(s.gripper.index, "state.gripper.index")] = closed + (opened - closed) * opening
    return out


def _signed_quats(values: np.ndarray, rep: str, rule: str) -> np.ndarray:
    q = values if rep == "quat_xyzw" else np.roll(values, -1, axis=-1)
    if rule in ("hemisphere", "continuous"):
        q = hemisphere_quat_xyzw(q)
    if rule == "continuous" and len(q) > 1:
        flips = np.sum(q[1:] * q[:-1], axis=-1) < 0
        sign = np.concatenate([[1.0], np.cumprod(np.where(flips, -1.0, 1.0))])
        q = q * sign[:, None]
    return q if rep == "quat_xyzw" else np.roll(q, 1, axis=-1)


def _motion_index(steps: int, lag: int) -> np.ndarray:
    """For each action row ``t``, the common step it carries: ``t + lag - 1``."""
    return np.arange(steps) + lag - 1


def _ee_blocks(
    a: ActionConventions, kind: str, data_poses: np.ndarray, lag: int
) -> tuple[np.ndarray, np.ndarray]:
    steps = data_poses.shape[0]
    p, R = data_poses[:, :3, 3], data_poses[:, :3, :3]
    rep = _need(a.rotation, "action.rotation")
    unit = _angle_unit(rep, a.rotation_unit, "action")
    if kind == "ee_absolute":
        target = np.clip(np.arange(steps) + lag, 0, steps - 1)
        trans, R_out = p[target], R[target]
    else:
        frame = _need(a.frame, "action.frame")
        m = _motion_index(steps, lag)
        valid = (m >= 0) & (m <= steps - 2)
        mi = m.clip(0, max(steps - 2, 0))
        dp = p[np.minimum(mi + 1, steps - 1)] - p[mi]
        if frame == "base":
            R_out = R[np.minimum(mi + 1, steps - 1)] @ np.swapaxes(R[mi], -1, -2)
        else:
            dp = np.einsum("tji,tj->ti", R[mi], dp)
            R_out = np.swapaxes(R[mi], -1, -2) @ R[np.minimum(mi + 1, steps - 1)]
        dp = np.where(valid[:, None], dp, 0.0)
        R_out = np.where(valid[:, None, None], R_out, np.eye(3))
        trans = dp
    length = LENGTH_UNITS[_need(a.translation_unit, "action.translation_unit")]
    trans = _need(a.translation_scaling, "action.translation_scaling").apply(trans / length)
    rot = encode_rotation(R_out, rep, unit)
    if ROTATION_SIZES[rep] == 3:
        rot = _need(a.rotation_scaling, "action.rotation_scaling").apply(rot)
    return trans, rot


def _joint_block(kind: str, q: np.ndarray, lag: int, timestamps: Any, c: Conventions) -> np.ndarray:
    steps = q.shape[0]
    if kind == "joint_absolute":
        return q[np.clip(np.arange(steps) + lag, 0, steps - 1)]
    m = _motion_index(steps, lag)
    valid = (m >= 0) & (m <= steps - 2)
    mi = m.clip(0, max(steps - 2, 0))
    dq = np.where(valid[:, None], q[np.minimum(mi + 1, steps - 1)] - q[mi], 0.0)
    if kind == "joint_delta":
        return dq
    return dq * _need(c.control_hz, "control_hz")


def _encode_gripper(g: GripperEncoding, opening: np.ndarray) -> np.ndarray:
    mode = _need(g.mode, "action.gripper.mode")
    lo, hi = _need(g.range, "action.gripper.range")
    if mode == "toggle":
        change = np.concatenate([[False], opening[1:] != opening[:-1]])
        return np.where(change, hi - lo, 0.0)
    closed, opened = g.closed_open("action.gripper")
    if mode == "absolute":
        return closed + (opened - closed) * opening
    return (opened - closed) * np.diff(opening, prepend=opening[:1])


# --- foreign -> common ---------------------------------------------------------------------------


def to_common(
    conventions: Conventions, episode: ForeignEpisode, config: Any = None
) -> CommonEpisode:
    """The common-representation episode of a foreign one (:func:`to_foreign`'s inverse).

    Poses come from the state (or, without an end-effector state, from the URDF FK of the joints
    of ``config``, a :class:`~xembody.robots.config.RobotConfig`); the gap from the state's
    gripper; the commanded opening from the action's gripper, moved back by the lag (a delta or
    toggle gripper starts from the opening reached at the first step, rounded to 0 or 1). A field
    it needs that is undetermined raises :class:`ConfigError` naming it.
    """
    c = conventions
    steps = episode.num_steps
    if episode.state is not None and c.state.size:
        state = _rows(episode.state, c.state.size, "state", steps)
        poses = _decode_state_poses(c.state, state)
        width = None
        if c.state.gripper.index is not None:
            closed, opened = c.state.gripper.closed_open("state.gripper")
            v = state[:, _need(c.state.gripper.index, "state.gripper.index")]
            width = (v - closed) / (opened - closed) * OPENING_SCALE_M
    elif episode.joints is not None and config is not None:
        from xembody.normalize.state import tcp_poses

        poses = tcp_poses(config, np.asarray(episode.joints, np.float64))
        width = None
    else:
        raise ConfigError(
            "state: the episode has no end-effector state, and no joints with a robot for FK"
        )
    action = _rows(episode.action, c.action.size, "action", steps)
    opening = None
    g = c.action.gripper
    if g.index is not None:
        v = action[:, _need(g.index, "action.gripper.index")]
        initial = None if width is None else float(np.clip(width[0] / OPENING_SCALE_M, 0, 1))
        shifted = _decode_gripper(g, v, initial)
        lag = _need(c.action.lag, "action.lag")
        opening = shifted[np.clip(np.arange(steps) - lag + 1, 0, steps - 1)]
    return CommonEpisode(poses, width, opening, episode.joints, episode.timestamps)


def _rows(values: np.ndarray, size: int, name: str, steps: int) -> np.ndarray:
    arr = np.asarray(values, np.float64)
    if arr.ndim != 2 or arr.shape != (steps, size):
        raise RecordingError(f"{name}: expected shape {(steps, size)}, found {arr.shape}")
    return arr


def _decode_state_poses(s: StateConventions, state: np.ndarray) -> np.ndarray:
    steps = state.shape[0]
    unit = LENGTH_UNITS[_need(s.position_unit, "state.position_unit")]
    rep = _need(s.rotation, "state.rotation")
    start = _need(s.rotation_index, "state.rotation_index")
    R = decode_rotation(
        state[:, start : start + ROTATION_SIZES[rep]],
        rep,
        _angle_unit(rep, s.rotation_unit, "state"),
    )
    data = np.zeros((steps, 4, 4))
    data[:, :3, :3] = R
    p0 = _need(s.position_index, "state.position_index")
    data[:, :3, 3] = state[:, p0 : p0 + 3] * unit
    data[:, 3, 3] = 1.0
    base_inv = _need(s.base, "state.base").inverse().matrix
    tcp_inv = _need(s.tcp, "state.tcp").inverse().matrix
    return base_inv @ data @ tcp_inv


def _decode_gripper(g: GripperEncoding, v: np.ndarray, initial: float | None) -> np.ndarray:
    mode = _need(g.mode, "action.gripper.mode")
    if mode == "absolute":
        closed, opened = g.closed_open("action.gripper")
        return (v - closed) / (opened - closed)
    if initial is None:
        raise ConfigError(
            f"action.gripper.mode: a {mode} gripper needs the state's gripper for its start"
        )
    start = float(round(initial))
    if mode == "toggle":
        flips = np.cumsum(
            np.abs(v)
            > 0.5
            * abs(
                _need(g.range, "action.gripper.range")[1]
                - _need(g.range, "action.gripper.range")[0]
            )
        )
        return np.where(flips % 2 == 0, start, 1.0 - start)
    closed, opened = g.closed_open("action.gripper")
    return start + np.cumsum(v / (opened - closed))


def action_motion(
    conventions: Conventions, episode: ForeignEpisode, poses: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The motion each end-effector action commands, in the common convention.

    ``poses  # (T, 4, 4)``: the episode's canonical TCP poses (:func:`to_common`). Returns
    ``(dp  # (T, 3) m, R_delta  # (T, 3, 3), valid  # (T,) bool)`` in the canonical base frame:
    row ``t`` is the motion from pose ``t`` that the action of step ``t`` (lag undone) commands,
    ``p[t] + dp[t]`` and ``R_delta[t] @ R[t]`` its target; rows no action commands (the lag's
    ends, the last step) are zero, identity and not ``valid``. For ``ee_delta`` it is the
    decoded delta applied to the data's own pose (base or tool frame), for ``ee_absolute`` the
    decoded target pose, both mapped back through the ``base``/``tcp`` frames.
    """
    c = conventions
    a = c.action
    kind = _need(a.kind, "action.kind")
    if kind not in ("ee_delta", "ee_absolute"):
        raise ConfigError(f"action.kind: {kind!r} commands joints, not an end-effector motion")
    steps = episode.num_steps
    action = _rows(episode.action, a.size, "action", steps)
    P = np.asarray(poses, np.float64)
    base = _need(c.state.base, "state.base").matrix
    tcp = _need(c.state.tcp, "state.tcp").matrix
    D = base @ P @ tcp
    lag = _need(a.lag, "action.lag")
    rep = _need(a.rotation, "action.rotation")
    unit = _angle_unit(rep, a.rotation_unit, "action")
    start = _need(a.translation_index, "action.translation_index")
    length = LENGTH_UNITS[_need(a.translation_unit, "action.translation_unit")]
    trans = (
        _need(a.translation_scaling, "action.translation_scaling").invert(
            action[:, start : start + 3]
        )
        * length
    )
    r0 = _need(a.rotation_index, "action.rotation_index")
    values = action[:, r0 : r0 + ROTATION_SIZES[rep]]
    if ROTATION_SIZES[rep] == 3:
        values = _need(a.rotation_scaling, "action.rotation_scaling").invert(values)
    R_act = decode_rotation(values, rep, unit)
    # foreign row t carries common step m = t + lag - 1
    m = np.arange(steps) + lag - 1
    target = np.zeros((steps, 4, 4))
    target[:, 3, 3] = 1.0
    if kind == "ee_absolute":
        target[:, :3, :3], target[:, :3, 3] = R_act, trans
    else:
        frame = _need(a.frame, "action.frame")
        Dm = D[m.clip(0, steps - 1)]
        if frame == "base":
            target[:, :3, :3] = R_act @ Dm[:, :3, :3]
            target[:, :3, 3] = Dm[:, :3, 3] + trans
        else:
            target[:, :3, :3] = Dm[:, :3, :3] @ R_act
            target[:, :3, 3] = Dm[:, :3, 3] + np.einsum("tij,tj->ti", Dm[:, :3, :3], trans)
    goal = np.linalg.inv(base) @ target @ np.linalg.inv(tcp)
    dp = np.zeros((steps, 3))
    R_delta = np.broadcast_to(np.eye(3), (steps, 3, 3)).copy()
    valid = np.zeros(steps, dtype=bool)
    ok = (m >= 0) & (m <= steps - 2)
    rows = np.flatnonzero(ok)
    dp[m[rows]] = goal[rows, :3, 3] - P[m[rows], :3, 3]
    R_delta[m[rows]] = goal[rows, :3, :3] @ np.swapaxes(P[m[rows], :3, :3], -1, -2)
    valid[m[rows]] = True
    return dp, R_delta, valid


# --- helpers ---------------------------------------------------------------------------------------


def _need(value: Maybe[T], name: str) -> T:
    if isinstance(value, Undetermined):
        raise ConfigError(f"{name}: undetermined ({value.reason}); set it in the card")
    return value


def _angle_unit(rep: str, unit: Maybe[str], where: str) -> str:
    return _need(unit, f"{where}.rotation_unit") if has_angles(rep) else "rad"


def _choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    from xembody.errors import check_choice

    check_choice(name, str(value), choices)
    if not isinstance(value, str):
        raise ConfigError(f"{name}: expected a string, found {value!r}")


def _index(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ConfigError(f"{name}: expected a column index >= 0, found {value!r}")
    return value


def _block(start: object, width: int, size: int, name: str) -> None:
    if is_determined(start):
        i = _index(name, start)
        if i + width > size:
            raise ConfigError(
                f"{name}: columns {i}..{i + width - 1} do not fit a vector of {size} columns"
            )


def _column(index: object, size: int, name: str) -> None:
    if is_determined(index) and index is not None and _index(name, index) >= size:
        raise ConfigError(f"{name}: column {index} does not fit a vector of {size} columns")


def _walk(obj: Any, prefix: str = "") -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    for f in fields(obj):
        value = getattr(obj, f.name)
        name = f"{prefix}{f.name}"
        if hasattr(value, "__dataclass_fields__") and not isinstance(
            value, Undetermined | Transform | Scaling
        ):
            out += _walk(value, name + ".")
        else:
            out.append((name, value))
    return out


def _to_data(value: Any) -> Any:
    if isinstance(value, Undetermined):
        return {"undetermined": value.reason}
    if isinstance(value, Transform):
        return {
            "translation": list(value.translation),
            "quaternion_xyzw": list(value.quaternion_xyzw),
        }
    if isinstance(value, Scaling):
        return {
            "scale": list(value.scale),
            "offset": list(value.offset),
            "normalization": value.normalization,
        }
    if hasattr(value, "__dataclass_fields__"):
        return {f.name: _to_data(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, tuple):
        return list(value)
    return value


def _from_data(cls: type, data: Any, prefix: str) -> Any:
    where = prefix.rstrip(".") or "conventions"
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected an object, found {data!r}")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(f"{prefix}{unknown[0]}: unknown field; expected one of {sorted(known)}")
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        dotted = f"{prefix}{name}"
        nested = _NESTED_TYPES.get((cls.__name__, name))
        if isinstance(value, dict) and set(value) == {"undetermined"}:
            kwargs[name] = Undetermined(str(value["undetermined"]))
        elif nested is not None and nested in (StateConventions, ActionConventions,
                                               GripperEncoding):  # fmt: skip
            kwargs[name] = _from_data(nested, value, dotted + ".")
        elif nested is Transform:
            kwargs[name] = _wrap(dotted, lambda v=value: Transform.from_dict(v))
        elif nested is Scaling:
            if not isinstance(value, dict):
                raise ConfigError(f"{dotted}: expected an object, found {value!r}")
            kwargs[name] = _wrap(dotted, lambda v=value: Scaling(**v))
        elif isinstance(value, list):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return _wrap(where, lambda: cls(**kwargs))


def _wrap(where: str, make: Any) -> Any:
    try:
        return make()
    except ConfigError as exc:
        text = str(exc)
        raise ConfigError(text if text.startswith(where) else f"{where}: {text}") from None
    except TypeError as exc:
        raise ConfigError(f"{where}: {exc}") from None


_NESTED_TYPES: dict[tuple[str, str], type] = {
    ("Conventions", "state"): StateConventions,
    ("Conventions", "action"): ActionConventions,
    ("StateConventions", "gripper"): GripperEncoding,
    ("ActionConventions", "gripper"): GripperEncoding,
    ("StateConventions", "base"): Transform,
    ("StateConventions", "tcp"): Transform,
    ("ActionConventions", "translation_scaling"): Scaling,
    ("ActionConventions", "rotation_scaling"): Scaling,
}

__all__ = [
    "ACTION_KINDS",
    "DELTA_FRAMES",
    "GRIPPER_MODES",
    "LENGTH_UNITS",
    "NORMALIZATIONS",
    "POLARITIES",
    "QUAT_SIGNS",
    "ActionConventions",
    "CommonEpisode",
    "Conventions",
    "ForeignEpisode",
    "GripperEncoding",
    "Scaling",
    "StateConventions",
    "Undetermined",
    "action_motion",
    "is_determined",
    "to_common",
    "to_foreign",
]
