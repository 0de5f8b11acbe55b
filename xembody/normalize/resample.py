"""Resampling a TCP trajectory to a fixed control rate (docs/conventions.md: 20 Hz unless stated).

Positions (and joint positions) are interpolated linearly, orientations by slerp along the shorter
arc, and the gripper by zero-order hold (the latest sample at or before each new time; default) or
by the nearest sample. New times are ``t0 + k / rate_hz`` for every ``k`` with the time not past
the last sample. Two times count as equal within :data:`TIME_TOLERANCE` (1e-9 s: the rounding of
``k / rate_hz``) or :data:`SAMPLE_TOLERANCE` of the median sample period, whichever is larger:
timestamps stored as float32 (LeRobot, RLDS) are off by up to 1e-7 of their value, and a new time
on a sample must still hold that sample, not the one before. Vectorized: one ``searchsorted`` for all new
times, no per-step loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from xembody.errors import ConfigError, RecordingError, closest
from xembody.normalize._checks import float_array
from xembody.normalize.rotations import canonical_quat_xyzw, quat_slerp

GRIPPER_MODES: tuple[str, ...] = ("hold", "nearest")
#: Seconds within which two times count as equal (absorbs rounding of ``k / rate_hz``).
TIME_TOLERANCE = 1e-9
#: ... or this fraction of the median sample period, if larger (float32 timestamps).
SAMPLE_TOLERANCE = 1e-3


def check_timestamps(timestamps: np.ndarray) -> np.ndarray:
    """``timestamps  # (T,)`` as float64 if finite and strictly increasing, else RecordingError."""
    t = float_array(timestamps, "timestamps", (None,))
    if t.ndim != 1 or t.shape[0] < 1:
        raise RecordingError(f"timestamps: expected shape (T,) with T >= 1, found {t.shape}")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0)) + 1
        if dt[i - 1] == 0:
            raise RecordingError(
                f"timestamps: duplicate timestamp {t[i]!r} at index {i} (same as index {i - 1}); "
                "expected strictly increasing times"
            )
        raise RecordingError(
            f"timestamps: not increasing at index {i}: {t[i]!r} < {t[i - 1]!r} at index {i - 1}; "
            "expected strictly increasing times"
        )
    return t


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A timed TCP trajectory (canonical base frame), validated on construction.

    ``timestamps  # (T,)`` seconds, strictly increasing; ``positions  # (T, 3)`` metres;
    ``quats_xyzw  # (T, 4)`` (normalized, ``qw >= 0``); ``gripper  # (T,)`` or ``(T, G)`` (any
    gripper quantity: opening, width or native positions); ``joint_positions  # (T, dof)`` or None.
    """

    timestamps: np.ndarray
    positions: np.ndarray
    quats_xyzw: np.ndarray
    gripper: np.ndarray
    joint_positions: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = check_timestamps(self.timestamps)
        n = t.shape[0]
        fields: dict[str, tuple[int | None, ...]] = {
            "positions": (n, 3),
            "quats_xyzw": (n, 4),
        }
        for name, shape in fields.items():
            arr = float_array(getattr(self, name), name, shape[1:])
            if arr.shape != shape:
                raise RecordingError(f"{name}: expected shape {shape}, found {arr.shape}")
            object.__setattr__(self, name, arr)
        norms = np.linalg.norm(self.quats_xyzw, axis=-1)
        if np.any(np.abs(norms - 1.0) > 1e-3):
            i = int(np.argmax(np.abs(norms - 1.0) > 1e-3))
            raise RecordingError(
                f"quats_xyzw: expected unit quaternions, found norm {norms[i]:.6g} at index {i}"
            )
        object.__setattr__(self, "quats_xyzw", canonical_quat_xyzw(self.quats_xyzw))
        g = float_array(self.gripper, "gripper", (), min_ndim=1)
        if g.ndim not in (1, 2) or g.shape[0] != n:
            raise RecordingError(f"gripper: expected shape ({n},) or ({n}, G), found {g.shape}")
        object.__setattr__(self, "gripper", g)
        if self.joint_positions is not None:
            q = float_array(self.joint_positions, "joint_positions", (None,))
            if q.ndim != 2 or q.shape[0] != n:
                raise RecordingError(f"joint_positions: expected shape ({n}, dof), found {q.shape}")
            object.__setattr__(self, "joint_positions", q)
        object.__setattr__(self, "timestamps", t)

    def __len__(self) -> int:
        return int(self.timestamps.shape[0])


def resample_trajectory(
    trajectory: Trajectory, rate_hz: float, *, gripper_mode: str = "hold"
) -> Trajectory:
    """``trajectory`` resampled at ``rate_hz`` (see the module docstring)."""
    rate = float(rate_hz)
    if not (math.isfinite(rate) and rate > 0):
        raise ConfigError(f"rate_hz: expected a positive number, found {rate_hz!r}")
    if gripper_mode not in GRIPPER_MODES:
        raise ConfigError(
            f"gripper_mode: expected one of {list(GRIPPER_MODES)}, found {gripper_mode!r}"
            f"{closest(str(gripper_mode), GRIPPER_MODES)}"
        )
    t = trajectory.timestamps
    t0, t_end = float(t[0]), float(t[-1])
    tol = TIME_TOLERANCE
    if t.shape[0] > 1:
        tol = max(tol, SAMPLE_TOLERANCE * float(np.median(np.diff(t))))
    count = math.floor((t_end - t0 + tol) * rate) + 1
    t_new = t0 + np.arange(count, dtype=np.float64) / rate
    if t.shape[0] == 1:
        idx = np.zeros(count, dtype=np.int64)
        frac = np.zeros(count)
        nxt = idx
    else:
        idx = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, t.shape[0] - 2)
        nxt = idx + 1
        frac = np.clip((t_new - t[idx]) / (t[nxt] - t[idx]), 0.0, 1.0)

    def lerp(x: np.ndarray) -> np.ndarray:
        f = frac.reshape(-1, *([1] * (x.ndim - 1)))
        return x[idx] + f * (x[nxt] - x[idx])

    if gripper_mode == "hold":
        # a sample within the tolerance after a new time counts as at it: k / rate and the
        # recorded k * dt differ by rounding, and resampling at the native rate must be identity
        g_idx = np.searchsorted(t, t_new + tol, side="right") - 1
    else:
        g_idx = np.where(frac > 0.5, nxt, idx)
    q = trajectory.joint_positions
    return Trajectory(
        timestamps=t_new,
        positions=lerp(trajectory.positions),
        quats_xyzw=quat_slerp(trajectory.quats_xyzw[idx], trajectory.quats_xyzw[nxt], frac),
        gripper=trajectory.gripper[g_idx],
        joint_positions=None if q is None else lerp(q),
    )


def resample(
    timestamps: np.ndarray,
    positions: np.ndarray,
    quats_xyzw: np.ndarray,
    gripper: np.ndarray,
    rate_hz: float,
    *,
    joint_positions: np.ndarray | None = None,
    gripper_mode: str = "hold",
) -> Trajectory:
    """Resample arrays at ``rate_hz``; see :class:`Trajectory` for the shapes."""
    traj = Trajectory(timestamps, positions, quats_xyzw, gripper, joint_positions)
    return resample_trajectory(traj, rate_hz, gripper_mode=gripper_mode)


__all__ = [
    "GRIPPER_MODES",
    "SAMPLE_TOLERANCE",
    "TIME_TOLERANCE",
    "Trajectory",
    "check_timestamps",
    "resample",
    "resample_trajectory",
]
