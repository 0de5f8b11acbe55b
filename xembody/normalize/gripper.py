"""Gripper mappings: native joint position <-> width (metres) <-> opening in [0, 1].

Conventions (docs/conventions.md):

- *width*: the physical gap between the fingers in metres, ``0`` = touching.
- *opening*: normalized target opening on one physical scale for every gripper: opening ``o``
  asks for a gap of ``o * OPENING_SCALE_M`` (0.08 m), clipped to the gripper's ``width_range``.
  **1 = open (80 mm, or the gripper's widest if narrower), 0 = fully closed.** One opening is then
  one gap on every robot: a per-gripper fraction would open a Robotiq 2F-85 to 99 mm and panda
  to 79 mm for the same command, and the open width would carry gripper identity.
- robosuite's gripper command is ``-1`` = open, ``+1`` = close, so
  ``opening = (1 - cmd) / 2`` and ``cmd = 1 - 2 * opening``.

A :class:`~xembody.robots.config.GripperConfig` gives the linear map: ``joint_names[0]`` at
``qpos_closed`` is ``width_range[0]`` (closed) and at ``qpos_open`` is ``width_range[1]`` (open).
Values outside are clipped to the range. A gripper of type ``"none"`` (or with no joints) has width
``0`` and opening ``0`` everywhere.

Native gripper positions are ``(..., G)`` with one column per ``joint_names`` entry, or
``(..., 1)`` / ``(T,)`` holding the first gripper joint only; only the first column is used (the
others mirror it), unless the config gives every joint's closed and open position
(``joint_qpos``: jaws on joints of their own), where all ``G`` columns give the width: the range
at the mean of the joints' fractions. With a measured ``gap_curve`` the width is interpolated in
it at that fraction instead of on the line. A batched first-joint-only input must carry the
trailing ``1``. A robot without a gripper may pass ``(..., 0)``.
"""

from __future__ import annotations

import numpy as np

from xembody.errors import ConfigError, RecordingError
from xembody.robots.config import GripperConfig

#: The gap (m) that opening 1.0 asks for on every gripper (docs/conventions.md, "Gripper").
OPENING_SCALE_M = 0.08


def _has_gripper(gripper: GripperConfig) -> bool:
    return gripper.type != "none" and bool(gripper.joint_names)


def _first_joint(gripper: GripperConfig, gripper_qpos: np.ndarray) -> np.ndarray:
    q = np.asarray(gripper_qpos, dtype=np.float64)
    if q.ndim >= 2 and q.shape[-1] == 0 and not _has_gripper(gripper):
        return np.zeros(q.shape[:-1])  # no gripper joints recorded for a robot without gripper
    if q.ndim >= 2 and q.shape[-1] == len(gripper.joint_names):
        return q[..., 0]
    if q.ndim >= 2 and q.shape[-1] != 1:
        raise RecordingError(
            f"gripper_qpos: expected shape (T,) or (T, {len(gripper.joint_names)}) for gripper "
            f"joints {list(gripper.joint_names)}, found {q.shape}"
        )
    return q[..., 0] if q.ndim >= 2 else q


def qpos_to_width(gripper: GripperConfig, gripper_qpos: np.ndarray) -> np.ndarray:
    """Finger gap in metres ``(...)`` from native gripper joint positions (clipped to range)."""
    full = np.asarray(gripper_qpos, dtype=np.float64)
    q = _first_joint(gripper, full)
    if not np.all(np.isfinite(q)):
        raise RecordingError("gripper_qpos: expected finite numbers, found NaN or inf")
    if not _has_gripper(gripper):
        return np.zeros(q.shape, dtype=np.float64)
    lo, hi = gripper.width_range
    if gripper.joint_qpos and full.ndim >= 2 and full.shape[-1] == len(gripper.joint_names) > 1:
        if not np.all(np.isfinite(full)):
            raise RecordingError("gripper_qpos: expected finite numbers, found NaN or inf")
        closed, opened = (np.array(v) for v in zip(*gripper.joint_qpos, strict=True))
        frac = np.mean((full - closed) / (opened - closed), axis=-1)
    else:
        frac = (q - gripper.qpos_closed) / (gripper.qpos_open - gripper.qpos_closed)
    if gripper.gap_curve:
        curve = np.asarray(gripper.gap_curve)
        return np.interp(frac, np.linspace(0.0, 1.0, len(curve)), curve)
    return np.clip(lo + frac * (hi - lo), lo, hi)


def _width_fraction(gripper: GripperConfig, width: np.ndarray) -> np.ndarray:
    """How far ``(...)`` from closed (0) to open (1) the gripper is at finger gaps ``width``."""
    if not _has_gripper(gripper):
        raise ConfigError("gripper.type: 'none' has no joint position to map a width to")
    lo, hi = gripper.width_range
    if hi == lo:
        raise ConfigError(f"gripper.width_range: expected min < max, found [{lo}, {hi}]")
    w = np.clip(np.asarray(width, dtype=np.float64), lo, hi)
    if not gripper.gap_curve:
        return (w - lo) / (hi - lo)
    curve = np.asarray(
        gripper.gap_curve
    )  # its inverse (it does not shrink; a flat stretch: its start)
    fracs = np.linspace(0.0, 1.0, len(curve))
    keep = np.concatenate([[True], np.diff(curve) > 0])
    return np.interp(w, curve[keep], fracs[keep])


def width_to_qpos(gripper: GripperConfig, width: np.ndarray) -> np.ndarray:
    """Native position of the first gripper joint ``(...)`` for finger gaps in metres."""
    frac = _width_fraction(gripper, width)
    return gripper.qpos_closed + frac * (gripper.qpos_open - gripper.qpos_closed)


def width_to_joint_qpos(gripper: GripperConfig, width: float) -> np.ndarray:
    """Every gripper joint's position ``(G,)`` (``joint_names`` order) at finger gap ``width``:
    each at the same fraction of its way from closed to open (``qpos_pairs``)."""
    frac = float(_width_fraction(gripper, np.asarray(width)))
    return np.array([c + frac * (o - c) for c, o in gripper.qpos_pairs])


def width_to_opening(gripper: GripperConfig, width: np.ndarray) -> np.ndarray:
    """Opening in ``[0, 1]`` (1 = open) ``(...)`` from finger gaps in metres (``/ OPENING_SCALE_M``)."""
    w = np.asarray(width, dtype=np.float64)
    if not _has_gripper(gripper):
        return np.zeros(w.shape, dtype=np.float64)
    return np.clip(w / OPENING_SCALE_M, 0.0, 1.0)


def opening_to_width(gripper: GripperConfig, opening: np.ndarray) -> np.ndarray:
    """Target gap in metres ``(...)`` for openings in ``[0, 1]`` (clipped to ``width_range``)."""
    o = np.clip(np.asarray(opening, dtype=np.float64), 0.0, 1.0)
    if not _has_gripper(gripper):
        return np.zeros(o.shape, dtype=np.float64)
    lo, hi = gripper.width_range
    return np.clip(o * OPENING_SCALE_M, lo, hi)


def qpos_to_opening(gripper: GripperConfig, gripper_qpos: np.ndarray) -> np.ndarray:
    """Opening in ``[0, 1]`` ``(...)`` from native gripper joint positions."""
    return width_to_opening(gripper, qpos_to_width(gripper, gripper_qpos))


def opening_to_qpos(gripper: GripperConfig, opening: np.ndarray) -> np.ndarray:
    """Native position of the first gripper joint ``(...)`` for openings in ``[0, 1]``."""
    return width_to_qpos(gripper, opening_to_width(gripper, opening))


def robosuite_command_to_opening(command: np.ndarray) -> np.ndarray:
    """Opening in ``[0, 1]`` from robosuite gripper commands (-1 open, +1 close; clipped)."""
    c = np.clip(np.asarray(command, dtype=np.float64), -1.0, 1.0)
    return (1.0 - c) / 2.0


def opening_to_robosuite_command(opening: np.ndarray) -> np.ndarray:
    """robosuite gripper command in ``[-1, 1]`` (-1 open, +1 close) from openings in ``[0, 1]``."""
    o = np.clip(np.asarray(opening, dtype=np.float64), 0.0, 1.0)
    return 1.0 - 2.0 * o


__all__ = [
    "OPENING_SCALE_M",
    "opening_to_qpos",
    "opening_to_robosuite_command",
    "opening_to_width",
    "qpos_to_opening",
    "qpos_to_width",
    "robosuite_command_to_opening",
    "width_to_joint_qpos",
    "width_to_opening",
    "width_to_qpos",
]
