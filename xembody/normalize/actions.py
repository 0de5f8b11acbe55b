"""The 7-D common action ``[dx, dy, dz, droll, dpitch, dyaw, gripper]`` and its exact inverse.

For TCP poses ``T_t = [R_t, p_t]`` in the canonical base frame (docs/conventions.md, "7-D common
action"):

- translation ``p[t+1] - p[t]`` (canonical base frame);
- rotation ``R_delta = R[t+1] @ R[t].T`` (also in the base frame), encoded as extrinsic x-y-z Euler
  angles (``rotation="rpy"``, default) or as a rotation vector (``rotation="axis_angle"``):
  :func:`encode_rotation_delta`, inverted by :func:`decode_rotation_delta`. These two are the
  convention, written once: computing actions here and applying them in the simulated arms'
  target tracker (:mod:`xembody.envs.control`) both go through them;
- gripper: the absolute target opening in ``[0, 1]`` (1 = open) *commanded at step t*, i.e. while
  the arm moves from pose ``t`` to pose ``t + 1``.

Action ``t`` is the motion from step ``t`` to ``t + 1``: ``T`` poses give ``T - 1`` actions.
:func:`integrate_actions` inverts :func:`actions_from_poses` exactly (to float64 rounding).
These are raw actions (metres, radians); :class:`~xembody.normalize.scaling.ActionScaler` maps them
to the stored ``[-1, 1]`` action.
"""

from __future__ import annotations

from typing import TypedDict, Unpack

import numpy as np

from xembody.errors import RecordingError
from xembody.normalize._checks import check_poses, check_rotation, float_array
from xembody.normalize.gripper import width_to_opening
from xembody.normalize.rotations import (
    matrix_to_quat_xyzw,
    quat_conjugate,
    quat_multiply,
    quat_to_rotvec,
    quat_to_rpy,
    rotvec_to_matrix,
    rpy_to_matrix,
)
from xembody.normalize.state import assemble_state, gripper_widths, state_quat_xyzw, tcp_poses
from xembody.robots.config import RobotConfig


def _step_gripper(gripper_open: np.ndarray, n_poses: tuple[int, ...]) -> np.ndarray:
    """Per-action openings ``(..., T-1)`` from ``(..., T)`` (last dropped) or ``(..., T-1)``."""
    g = float_array(gripper_open, "gripper_open", (), min_ndim=1)
    *lead, T = n_poses
    if g.shape == (*lead, T):
        g = g[..., :-1]
    elif g.shape != (*lead, T - 1):
        raise RecordingError(
            f"gripper_open: expected shape {(*lead, T)} (one per pose; the last is unused) or "
            f"{(*lead, T - 1)} (one per action), found {g.shape}"
        )
    if np.any((g < 0.0) | (g > 1.0)):
        bad = np.argwhere((g < 0.0) | (g > 1.0))[0]
        raise RecordingError(
            f"gripper_open: expected openings in [0, 1] (1 = open), found {g[tuple(bad)]} at "
            f"index {tuple(bad.tolist())}"
        )
    return g


def _encode_quat(q_delta: np.ndarray, rotation: str) -> np.ndarray:
    """The action's rotation dims ``(..., 3)`` of delta rotations given as quaternions."""
    return quat_to_rpy(q_delta) if rotation == "rpy" else quat_to_rotvec(q_delta)


def encode_rotation_delta(R_delta: np.ndarray, rotation: str = "rpy") -> np.ndarray:
    """The action's rotation dims ``(..., 3)`` of ``R_delta = R[t+1] @ R[t].T  # (..., 3, 3)``.

    ``rotation="rpy"``: extrinsic x-y-z Euler angles (droll, dpitch, dyaw); ``"axis_angle"``: the
    rotation vector. Raw radians (unscaled).
    """
    check_rotation(rotation)
    return _encode_quat(matrix_to_quat_xyzw(R_delta), rotation)


def decode_rotation_delta(angles: np.ndarray, rotation: str = "rpy") -> np.ndarray:
    """``R_delta  # (..., 3, 3)`` of the action's rotation dims ``(..., 3)`` (raw radians).

    Inverse of :func:`encode_rotation_delta`; the next orientation is ``R_delta @ R[t]``.
    """
    check_rotation(rotation)
    return rpy_to_matrix(angles) if rotation == "rpy" else rotvec_to_matrix(angles)


def relative_rotations(R: np.ndarray) -> np.ndarray:
    """``R[t+1] @ R[t].T  # (..., T-1, 3, 3)`` from ``R  # (..., T, 3, 3)``."""
    return R[..., 1:, :, :] @ np.swapaxes(R[..., :-1, :, :], -1, -2)


def actions_from_poses(
    T_base_tcp: np.ndarray, gripper_open: np.ndarray, rotation: str = "rpy"
) -> np.ndarray:
    """Raw 7-D actions ``(..., T-1, 7)`` float64 from TCP poses.

    ``T_base_tcp  # (..., T, 4, 4)`` canonical-frame TCP poses (T >= 1);
    ``gripper_open  # (..., T)`` or ``(..., T-1)``: target opening in ``[0, 1]`` commanded at
    step ``t`` (a length-T series drops its last entry, which commands no recorded motion).
    """
    check_rotation(rotation)
    T = _checked_poses(T_base_tcp)
    return _assemble_actions(T, state_quat_xyzw(T[..., :3, :3]), gripper_open, rotation)


def _checked_poses(T_base_tcp: np.ndarray) -> np.ndarray:
    T = check_poses(float_array(T_base_tcp, "T_base_tcp", (None, 4, 4)), "T_base_tcp")
    if T.shape[-3] < 1:
        raise RecordingError("T_base_tcp: expected at least one pose, found 0")
    return T


def _assemble_actions(
    T: np.ndarray, quats: np.ndarray, gripper_open: np.ndarray, rotation: str
) -> np.ndarray:
    """Actions from checked poses ``T`` and their quaternions ``quats  # (..., T, 4)``.

    ``R[t+1] R[t]^T`` is taken as the quaternion product ``q[t+1] ⊗ conj(q[t])`` (the same
    rotation, without a second matrix-to-quaternion conversion).
    """
    g = _step_gripper(gripper_open, T.shape[:-2])
    q_delta = quat_multiply(quats[..., 1:, :], quat_conjugate(quats[..., :-1, :]))
    out = np.empty((*T.shape[:-3], T.shape[-3] - 1, 7), dtype=np.float64)
    out[..., :3] = T[..., 1:, :3, 3] - T[..., :-1, :3, 3]
    out[..., 3:6] = _encode_quat(q_delta, rotation)
    out[..., 6] = g
    return out


def states_and_actions_from_poses(
    T_base_tcp: np.ndarray,
    gripper_width: np.ndarray,
    gripper_open: np.ndarray,
    rotation: str = "rpy",
) -> tuple[np.ndarray, np.ndarray]:
    """``(state  # (..., T, 8) float32, action  # (..., T-1, 7) float64)`` from TCP poses.

    The values of :func:`~xembody.normalize.state.state_from_poses` and
    :func:`actions_from_poses`, sharing one check and one quaternion conversion.
    """
    check_rotation(rotation)
    T = _checked_poses(T_base_tcp)
    quats = state_quat_xyzw(T[..., :3, :3])  # the state's sign rule; deltas do not depend on it
    return assemble_state(T, quats, gripper_width), _assemble_actions(
        T, quats, gripper_open, rotation
    )


def _prefix_products(M: np.ndarray) -> np.ndarray:
    """``P[k] = M[k] @ M[k-1] @ ... @ M[0]`` for ``M  # (..., N, 3, 3)`` in log2(N) batched steps."""
    P = M.copy()
    n = P.shape[-3]
    shift = 1
    while shift < n:
        P[..., shift:, :, :] = P[..., shift:, :, :] @ P[..., :-shift, :, :]
        shift *= 2
    return P


def integrate_actions(T0: np.ndarray, actions: np.ndarray, rotation: str = "rpy") -> np.ndarray:
    """TCP poses ``(..., T, 4, 4)`` reached from ``T0  # (..., 4, 4)`` by raw ``actions``.

    ``actions  # (..., T-1, 7)`` raw (unscaled) actions; pose ``t+1`` is
    ``[R_delta[t] @ R[t], p[t] + dp[t]]``. Exact inverse of :func:`actions_from_poses`. The
    rotation chain is a parallel prefix product (no per-step Python loop).
    """
    check_rotation(rotation)
    T0 = check_poses(float_array(T0, "T0", (4, 4)), "T0")
    a = float_array(actions, "actions", (None, 7))
    if a.shape[:-2] != T0.shape[:-2]:
        raise RecordingError(
            f"actions: expected batch shape {T0.shape[:-2]} to match T0, found {a.shape[:-2]}"
        )
    n = a.shape[-2]
    R_delta = decode_rotation_delta(a[..., 3:6], rotation)
    out = np.zeros((*a.shape[:-2], n + 1, 4, 4), dtype=np.float64)
    out[..., 3, 3] = 1.0
    out[..., 0, :, :] = T0
    if n:
        out[..., 1:, :3, :3] = _prefix_products(R_delta) @ T0[..., None, :3, :3]
        out[..., 1:, :3, 3] = T0[..., None, :3, 3] + np.cumsum(a[..., :3], axis=-2)
    return out


class JointActionOptions(TypedDict, total=False):
    """The keyword options of :func:`states_and_actions_from_joints` (its defaults apply), also
    taken by :func:`actions_from_joints`."""

    gripper_open: np.ndarray | None
    rotation: str


def actions_from_joints(
    config: RobotConfig,
    q: np.ndarray,
    gripper_qpos: np.ndarray,
    **options: Unpack[JointActionOptions],
) -> np.ndarray:
    """Raw 7-D actions ``(..., T-1, 7)`` float64 from native joint positions (FK first).

    ``q  # (..., T, dof)`` in ``config.joint_names`` order. ``rotation``: the rotation encoding
    of the action (default ``"rpy"``). The gripper target of action ``t`` is
    ``gripper_open`` when given (``(..., T)`` or ``(..., T-1)``, the commanded opening, e.g.
    :func:`~xembody.normalize.gripper.robosuite_command_to_opening` of the native command), else
    the opening *reached* at step ``t + 1`` from ``gripper_qpos  # (..., T)`` or ``(..., T, G)``.
    Prefer the commanded opening: fingers blocked by a grasped object never reach 0, so the
    reached opening under-states a close command.
    """
    _, actions = states_and_actions_from_joints(config, q, gripper_qpos, **options)
    return actions


def states_and_actions_from_joints(
    config: RobotConfig,
    q: np.ndarray,
    gripper_qpos: np.ndarray,
    *,
    gripper_open: np.ndarray | None = None,
    rotation: str = "rpy",
) -> tuple[np.ndarray, np.ndarray]:
    """``(state  # (..., T, 8) float32, action  # (..., T-1, 7) float64)`` with one FK pass.

    Same values as :func:`~xembody.normalize.state.state_from_joints` and
    :func:`actions_from_joints` (same arguments), at the cost of one forward kinematics.
    """
    T = tcp_poses(config, q)
    widths = gripper_widths(config, gripper_qpos, T.shape[:-2])  # (..., T)
    if gripper_open is None:
        gripper_open = width_to_opening(config.gripper, widths)[..., 1:]
    return states_and_actions_from_poses(T, widths, gripper_open, rotation)


__all__ = [
    "JointActionOptions",
    "actions_from_joints",
    "actions_from_poses",
    "decode_rotation_delta",
    "encode_rotation_delta",
    "integrate_actions",
    "relative_rotations",
    "states_and_actions_from_joints",
    "states_and_actions_from_poses",
]
