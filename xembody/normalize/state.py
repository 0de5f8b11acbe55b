"""The 8-D state ``[x, y, z, qx, qy, qz, qw, gripper_width]`` (docs/conventions.md, "8-D state").

Position in metres and xyzw orientation (unit norm) of the TCP in the canonical base frame, and
the physical finger gap in metres. Always computed from joint positions by URDF forward
kinematics (:func:`state_from_joints`); :func:`state_from_poses` is the pose-level half.

Quaternion sign: the hemisphere of the working orientation, ``q . q_ref >= 0`` with ``q_ref`` =
gripper pointing down (:data:`~xembody.normalize.rotations.Q_REF_XYZW`, 180 deg about x). The sign
boundary lies 180 degrees away from every pose the robots work in, so the stored quaternion is
continuous along an episode. (Version 1.x datasets used ``qw >= 0``, whose boundary is exactly at
gripper-down.)

Gripper width: the gap between the finger pads, by URDF FK of every gripper joint for grippers
whose registry entry names its ``pads`` (linkage grippers), else the gripper's linear map of its
first joint (prismatic fingers); :func:`gripper_widths`.
"""

from __future__ import annotations

import numpy as np

from xembody.errors import RecordingError
from xembody.normalize._checks import check_poses, float_array
from xembody.normalize.gripper import qpos_to_width
from xembody.normalize.rotations import hemisphere_quat_xyzw
from xembody.robots.config import RobotConfig
from xembody.robots.transforms import matrix_to_quat_xyzw

STATE_DIMS: tuple[str, ...] = ("x", "y", "z", "qx", "qy", "qz", "qw", "gripper_width")


def state_from_poses(T_base_tcp: np.ndarray, gripper_width: np.ndarray) -> np.ndarray:
    """8-D states ``(..., T, 8)`` float32.

    ``T_base_tcp  # (..., T, 4, 4)`` TCP poses in the canonical base frame;
    ``gripper_width  # (..., T)`` finger gap in metres (stored as given).
    """
    T = check_poses(float_array(T_base_tcp, "T_base_tcp", (4, 4)), "T_base_tcp")
    return assemble_state(T, state_quat_xyzw(T[..., :3, :3]), gripper_width)


def state_quat_xyzw(R: np.ndarray) -> np.ndarray:
    """The state's quaternions ``(..., 4)`` xyzw of rotations ``R  # (..., 3, 3)`` (q . q_ref >= 0)."""
    return hemisphere_quat_xyzw(matrix_to_quat_xyzw(R))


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
    """Finger gaps ``steps``-shaped from native gripper positions ``steps`` or ``(*steps, G)``.

    A gripper with ``pads`` takes its gap from the forward kinematics of all ``G`` joints when
    they are given; a recording that holds only the first gripper joint (ingested from a source
    that gave a width, converted by the same linear map) gets the linear map back, which returns
    the source's width exactly.
    """
    g = np.asarray(gripper_qpos, dtype=np.float64)
    if g.shape != steps and g.shape[:-1] != steps:
        raise RecordingError(
            f"gripper_qpos: expected shape {steps} or {(*steps, len(config.gripper.joint_names))} "
            f"(one row per joint row), found {g.shape}"
        )
    if config.gripper.pads and g.shape[:-1] == steps and g.shape[-1] > 1:
        from xembody.robots.pads import pad_gap

        if not np.all(np.isfinite(g)):
            raise RecordingError("gripper_qpos: expected finite numbers, found NaN or inf")
        return pad_gap(config, g)
    # (*steps,) holds the first gripper joint only: make that explicit for batched inputs
    return qpos_to_width(config.gripper, g[..., None] if g.shape == steps else g)


def state_from_joints(config: RobotConfig, q: np.ndarray, gripper_qpos: np.ndarray) -> np.ndarray:
    """8-D states ``(..., T, 8)`` float32 from native joint positions.

    ``q  # (..., T, dof)`` arm joints in ``config.joint_names`` order; ``gripper_qpos  # (..., T)``
    or ``(..., T, G)`` native gripper joints (see :func:`gripper_widths`).
    """
    T = tcp_poses(config, q)
    return state_from_poses(T, gripper_widths(config, gripper_qpos, T.shape[:-2]))


__all__ = [
    "STATE_DIMS",
    "assemble_state",
    "gripper_widths",
    "state_from_joints",
    "state_from_poses",
    "state_quat_xyzw",
    "tcp_poses",
]
