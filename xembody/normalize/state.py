"""The 8-D state ``[x, y, z, qx, qy, qz, qw, gripper_width]`` (``DESIGN.md``, "8-D state").

Position in metres and xyzw orientation (unit norm, ``qw >= 0``) of the TCP in the canonical base
frame, and the physical finger gap in metres. Always computed from joint positions by URDF forward
kinematics (:func:`state_from_joints`); :func:`state_from_poses` is the pose-level half.

Caveat of the ``qw >= 0`` sign rule (kept as ``DESIGN.md`` states it): it is discontinuous at
180-degree rotations, and the canonical gripper-down TCP orientation *is* one (180 deg about x,
``q = (1, 0, 0, 0)``). Near it, a tilt of a fraction of a milliradian about x flips the stored
quaternion between about ``(1, 0, 0, 0)`` and ``(-1, 0, 0, 0)``. The rotation is the same; the
actions (computed from matrices) are unaffected. Consumers comparing or regressing state
quaternions should compare rotations (``|q1 . q2|``), not raw components.
"""

from __future__ import annotations

import numpy as np

from xembody.errors import RecordingError
from xembody.normalize._checks import check_poses, float_array
from xembody.normalize.gripper import qpos_to_width
from xembody.robots.config import RobotConfig
from xembody.robots.transforms import matrix_to_quat_xyzw

STATE_DIMS: tuple[str, ...] = ("x", "y", "z", "qx", "qy", "qz", "qw", "gripper_width")


def state_from_poses(T_base_tcp: np.ndarray, gripper_width: np.ndarray) -> np.ndarray:
    """8-D states ``(..., T, 8)`` float32.

    ``T_base_tcp  # (..., T, 4, 4)`` TCP poses in the canonical base frame;
    ``gripper_width  # (..., T)`` finger gap in metres (stored as given).
    """
    T = check_poses(float_array(T_base_tcp, "T_base_tcp", (4, 4)), "T_base_tcp")
    return assemble_state(T, matrix_to_quat_xyzw(T[..., :3, :3]), gripper_width)


def assemble_state(T: np.ndarray, quats: np.ndarray, gripper_width: np.ndarray) -> np.ndarray:
    """States ``(..., T, 8)`` float32 from checked poses, their xyzw quaternions and widths."""
    width = float_array(gripper_width, "gripper_width", ())
    if width.shape != T.shape[:-2]:
        raise RecordingError(
            f"gripper_width: expected shape {T.shape[:-2]} (one per pose), found {width.shape}"
        )
    out = np.empty((*T.shape[:-2], 8), dtype=np.float32)
    out[..., :3] = T[..., :3, 3]
    out[..., 3:7] = quats
    out[..., 7] = width
    return out


def tcp_poses(config: RobotConfig, q: np.ndarray) -> np.ndarray:
    """``T_canonical_tcp  # (..., T, 4, 4)`` float64 by URDF FK of ``q  # (..., T, dof)``."""
    from xembody.robots.kinematics import kinematics_for

    arr = float_array(q, "q", (config.dof,))
    flat = arr.reshape(-1, config.dof)
    return kinematics_for(config).fk(flat).reshape(*arr.shape[:-1], 4, 4)


def gripper_widths(
    config: RobotConfig, gripper_qpos: np.ndarray, steps: tuple[int, ...]
) -> np.ndarray:
    """Finger gaps ``steps``-shaped from native gripper positions ``steps`` or ``(*steps, G)``."""
    g = np.asarray(gripper_qpos, dtype=np.float64)
    if g.shape != steps and g.shape[:-1] != steps:
        raise RecordingError(
            f"gripper_qpos: expected shape {steps} or {(*steps, len(config.gripper.joint_names))} "
            f"(one row per joint row), found {g.shape}"
        )
    # (*steps,) holds the first gripper joint only: make that explicit for batched inputs
    return qpos_to_width(config.gripper, g[..., None] if g.shape == steps else g)


def state_from_joints(config: RobotConfig, q: np.ndarray, gripper_qpos: np.ndarray) -> np.ndarray:
    """8-D states ``(..., T, 8)`` float32 from native joint positions.

    ``q  # (..., T, dof)`` arm joints in ``config.joint_names`` order; ``gripper_qpos  # (..., T)``
    or ``(..., T, G)`` native gripper joints (first column mapped by ``config.gripper``'s linear
    qpos -> width map, clipped to ``width_range``).
    """
    T = tcp_poses(config, q)
    return state_from_poses(T, gripper_widths(config, gripper_qpos, T.shape[:-2]))


__all__ = [
    "STATE_DIMS",
    "assemble_state",
    "gripper_widths",
    "state_from_joints",
    "state_from_poses",
    "tcp_poses",
]
