"""Rotation conversions, vectorized over any leading dimensions.

Conventions (``DESIGN.md``):

- Quaternions are scalar-last ``(x, y, z, w)``; canonical sign ``w >= 0``.
- ``rpy = (roll, pitch, yaw)`` are *extrinsic* x-y-z Euler angles: rotate about the fixed x axis by
  roll, then the fixed y axis by pitch, then the fixed z axis by yaw, i.e.
  ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` (scipy ``Rotation.from_euler("xyz", rpy)``).
  Returned angles lie in ``[-pi, pi]`` with ``pitch`` in ``[-pi/2, pi/2]``.
- Rotation vectors (axis-angle) are ``angle * unit_axis`` with ``angle`` in ``[0, pi]``.

All functions take and return float64 arrays; shapes are ``(..., 3)`` for angle triples and
rotation vectors, ``(..., 4)`` for quaternions and ``(..., 3, 3)`` for matrices.
"""

from __future__ import annotations

import numpy as np

from xembody.robots.transforms import matrix_to_quat_xyzw, quat_xyzw_to_matrix


#: The working orientation of the state's sign rule (docs/conventions.md, "8-D state"): the TCP
#: pointing straight down with the fingers closing along canonical y, 180 deg about x, xyzw.
Q_REF_XYZW: np.ndarray = np.array([1.0, 0.0, 0.0, 0.0])
Q_REF_XYZW.setflags(write=False)


def hemisphere_quat_xyzw(q: np.ndarray, q_ref: np.ndarray = Q_REF_XYZW) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` xyzw with the sign chosen so that ``q . q_ref >= 0``.

    The state's sign rule: with ``q_ref`` the working orientation (:data:`Q_REF_XYZW`), the sign
    boundary lies 180 degrees away from it, so the stored quaternion is continuous wherever the
    robots work. Exactly on the boundary (``q . q_ref == 0``) the ``w >= 0`` rule decides.
    """
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    dot = np.sum(q * np.asarray(q_ref, dtype=np.float64), axis=-1, keepdims=True)
    flip = (dot < 0) | ((dot == 0) & (q[..., 3:4] < 0))
    return np.where(flip, -q, q)


def canonical_quat_xyzw(q: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` xyzw with the sign chosen so that ``w >= 0``."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0, -q, q)


def quat_multiply(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Hamilton products ``q1 ⊗ q2  # (..., 4)`` of xyzw quaternions (rotation ``R1 @ R2``)."""
    q1 = np.asarray(q1, dtype=np.float64)
    q2 = np.asarray(q2, dtype=np.float64)
    x1, y1, z1, w1 = q1[..., 0], q1[..., 1], q1[..., 2], q1[..., 3]
    x2, y2, z2, w2 = q2[..., 0], q2[..., 1], q2[..., 2], q2[..., 3]
    out = np.empty(np.broadcast_shapes(q1.shape, q2.shape), dtype=np.float64)
    out[..., 0] = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
    out[..., 1] = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
    out[..., 2] = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2
    out[..., 3] = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    return out


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugates ``(..., 4)`` of xyzw quaternions (the inverse rotation for unit quaternions)."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` from extrinsic x-y-z angles ``(..., 3)`` (radians)."""
    rpy = np.asarray(rpy, dtype=np.float64)
    cr, cp, cy = np.cos(rpy[..., 0]), np.cos(rpy[..., 1]), np.cos(rpy[..., 2])
    sr, sp, sy = np.sin(rpy[..., 0]), np.sin(rpy[..., 1]), np.sin(rpy[..., 2])
    R = np.empty((*rpy.shape[:-1], 3, 3), dtype=np.float64)
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def quat_to_rpy(q: np.ndarray) -> np.ndarray:
    """Extrinsic x-y-z angles ``(..., 3)`` from xyzw quaternions ``(..., 4)``.

    Quaternion-based method of Bernardes & Viollet (2022), the one scipy uses: the middle angle
    comes from ``atan2`` of two well-conditioned norms and the outer angles from their half-sum and
    half-difference, so ``rpy_to_matrix(quat_to_rpy(q))`` reproduces ``q``'s rotation to rounding
    everywhere, gimbal lock (``pitch = ±pi/2``) included. In gimbal lock only ``roll ∓ yaw`` is
    defined; the split returned there is arbitrary but the rotation is exact.
    """
    q = np.asarray(q, dtype=np.float64)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    a, b, c, d = w - y, x + z, y + w, z - x
    pitch = 2.0 * np.arctan2(np.hypot(c, d), np.hypot(a, b)) - np.pi / 2
    half_sum = np.arctan2(b, a)
    half_diff = np.arctan2(d, c)
    roll = half_sum - half_diff
    yaw = half_sum + half_diff
    out = np.stack([roll, pitch, yaw], axis=-1)
    return (out + np.pi) % (2 * np.pi) - np.pi


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """Extrinsic x-y-z angles ``(..., 3)`` from rotation matrices ``(..., 3, 3)``."""
    return quat_to_rpy(matrix_to_quat_xyzw(R))


def rotvec_to_matrix(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` from rotation vectors ``(..., 3)`` (Rodrigues).

    Uses ``sin(t)/t`` and ``2 sin^2(t/2)/t^2`` through ``np.sinc``: no cancellation near 0.
    """
    rv = np.asarray(rotvec, dtype=np.float64)
    theta = np.linalg.norm(rv, axis=-1)
    a = np.sinc(theta / np.pi)[..., None, None]
    b = (0.5 * np.sinc(theta / (2 * np.pi)) ** 2)[..., None, None]
    K = np.zeros((*rv.shape[:-1], 3, 3), dtype=np.float64)
    K[..., 0, 1], K[..., 0, 2] = -rv[..., 2], rv[..., 1]
    K[..., 1, 0], K[..., 1, 2] = rv[..., 2], -rv[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -rv[..., 1], rv[..., 0]
    return np.eye(3) + a * K + b * (K @ K)


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(..., 3)`` (angle in ``[0, pi]``) from xyzw quaternions ``(..., 4)``."""
    q = canonical_quat_xyzw(q)
    v, w = q[..., :3], q[..., 3]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, w)
    small = s < 1e-8
    # angle / s -> 2 / w as s -> 0 (relative error of the limit below 1e-16 for s < 1e-8).
    factor = np.where(small, 2.0 / np.where(small, w, 1.0), angle / np.where(small, 1.0, s))
    return v * factor[..., None]


def matrix_to_rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(..., 3)`` from rotation matrices ``(..., 3, 3)``."""
    return quat_to_rotvec(matrix_to_quat_xyzw(R))


def rotvec_to_quat(rotvec: np.ndarray) -> np.ndarray:
    """xyzw quaternions ``(..., 4)`` with ``w >= 0`` from rotation vectors ``(..., 3)``."""
    rv = np.asarray(rotvec, dtype=np.float64)
    theta = np.linalg.norm(rv, axis=-1, keepdims=True)
    # sin(theta/2)/theta = 0.5 * sinc(theta / (2 pi)) (numpy's normalized sinc).
    q = np.concatenate([rv * 0.5 * np.sinc(theta / (2 * np.pi)), np.cos(theta / 2)], axis=-1)
    return canonical_quat_xyzw(q)


def quat_slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation between xyzw quaternions along the shorter arc.

    ``q0``, ``q1`` ``(..., 4)``, ``t`` ``(...)`` in ``[0, 1]``; returns ``(..., 4)`` with ``w >= 0``.
    Falls back to normalized linear interpolation where the arc is below 1e-6 rad (error < 1e-18).
    """
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.clip(np.abs(dot), -1.0, 1.0)
    omega = np.arccos(dot)
    sin_omega = np.sin(omega)
    tiny = sin_omega < 1e-6
    safe = np.where(tiny, 1.0, sin_omega)
    w0 = np.where(tiny, 1.0 - t, np.sin((1.0 - t) * omega) / safe)
    w1 = np.where(tiny, t, np.sin(t * omega) / safe)
    return canonical_quat_xyzw(w0 * q0 + w1 * q1)


__all__ = [
    "Q_REF_XYZW",
    "canonical_quat_xyzw",
    "hemisphere_quat_xyzw",
    "matrix_to_quat_xyzw",
    "matrix_to_rotvec",
    "matrix_to_rpy",
    "quat_conjugate",
    "quat_multiply",
    "quat_slerp",
    "quat_to_rotvec",
    "quat_to_rpy",
    "quat_xyzw_to_matrix",
    "rotvec_to_matrix",
    "rotvec_to_quat",
    "rpy_to_matrix",
]
