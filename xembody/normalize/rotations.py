"""Rotation conversions and sign rules: thin xyzw wrappers over scipy's ``Rotation``.

scipy's :class:`~scipy.spatial.transform.Rotation` is xembody's one rotation implementation
(N-D batches, Shepperd's matrix-to-quaternion, Bernardes-Viollet Euler angles, series expansions
near zero angle). This module only fixes the conventions (docs/conventions.md) and is vectorized
over any leading dimensions:

- Quaternions are scalar-last ``(x, y, z, w)``. Two sign rules: :func:`canonical_quat_xyzw`
  (``w >= 0``, what the conversions return) and :func:`hemisphere_quat_xyzw` (the state's rule,
  ``q . q_ref >= 0`` with :data:`Q_REF_XYZW`).
- ``rpy = (roll, pitch, yaw)`` are *extrinsic* x-y-z Euler angles
  (:data:`~xembody.robots.transforms.EULER_SEQ`): ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``. Returned
  angles lie in ``[-pi, pi]`` with ``pitch`` in ``[-pi/2, pi/2]``; in gimbal lock yaw is 0 and the
  rotation is still exact.
- Rotation vectors (axis-angle) are ``angle * unit_axis`` with ``angle`` in ``[0, pi]``.
- Foreign representations (:data:`ROTATION_REPRESENTATIONS`, what ``xembody audit`` tells apart
  and the conventions vocabulary names): :func:`encode_rotation` and :func:`decode_rotation`.

The matrix-level conversions are defined in :mod:`xembody.robots.transforms` (robots/ needs them
and may not import normalize/) and re-exported here. The action's rotation encoding, built on
these, is :func:`xembody.normalize.actions.encode_rotation_delta` and its inverse.

All functions take and return float64 arrays; shapes are ``(..., 3)`` for angle triples and
rotation vectors, ``(..., 4)`` for quaternions and ``(..., 3, 3)`` for matrices.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from xembody.robots.transforms import (
    EULER_SEQ,
    angle_between,
    matrix_to_quat_xyzw,
    matrix_to_rotvec,
    matrix_to_rpy,
    quat_xyzw_to_matrix,
    rotation_angle,
    rotvec_to_matrix,
    rpy_to_matrix,
)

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
    """Products ``q1 ⊗ q2  # (..., 4)`` of unit xyzw quaternions (rotation ``R1 @ R2``), broadcast."""
    return np.asarray((Rotation.from_quat(q1) * Rotation.from_quat(q2)).as_quat())


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugates ``(..., 4)`` of xyzw quaternions (the inverse rotation for unit quaternions)."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def quat_to_rpy(q: np.ndarray) -> np.ndarray:
    """Extrinsic x-y-z angles ``(..., 3)`` from xyzw quaternions ``(..., 4)`` (either sign)."""
    return np.asarray(Rotation.from_quat(q).as_euler(EULER_SEQ, suppress_warnings=True))


def quat_to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(..., 3)`` (angle in ``[0, pi]``) from xyzw quaternions ``(..., 4)``."""
    return np.asarray(Rotation.from_quat(q).as_rotvec())


def rotvec_to_quat(rotvec: np.ndarray) -> np.ndarray:
    """xyzw quaternions ``(..., 4)`` with ``w >= 0`` from rotation vectors ``(..., 3)``."""
    return np.asarray(Rotation.from_rotvec(np.asarray(rotvec, np.float64)).as_quat(canonical=True))


def quat_angle_between(q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    """Geodesic angle in radians ``(...)`` between the rotations of quaternions
    ``q_a, q_b  # (..., 4)`` (xyzw, normalized here; the sign of either does not matter)."""
    return angle_between(quat_xyzw_to_matrix(q_a), quat_xyzw_to_matrix(q_b))


def quat_slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation between xyzw quaternions along the shorter arc.

    ``q0``, ``q1`` ``(..., 4)``, ``t`` ``(...)`` in ``[0, 1]``; returns ``(..., 4)`` with ``w >= 0``:
    ``q0 ⊗ (q0⁻¹ ⊗ q1)^t``, the power taken on the rotation vector (angle <= pi: the short way).
    """
    r0 = Rotation.from_quat(q0)
    step = (r0.inv() * Rotation.from_quat(q1)).as_rotvec()
    t = np.asarray(t, dtype=np.float64)[..., None]
    return np.asarray((r0 * Rotation.from_rotvec(t * step)).as_quat(canonical=True))


#: The twelve Euler axis orders (six Tait-Bryan, six proper), each extrinsic or intrinsic.
EULER_ORDERS: tuple[str, ...] = (
    "xyz", "xzy", "yxz", "yzx", "zxy", "zyx", "xyx", "xzx", "yxy", "yzy", "zxz", "zyz",
)  # fmt: skip
#: Every rotation representation by name, with its number of values. Euler angles are named
#: ``euler_<order>_<extrinsic|intrinsic>`` (scipy's lowercase and uppercase sequences); ``rot6d``
#: is the first two rows of the matrix, row-major (pytorch3d's ``matrix_to_rotation_6d``);
#: ``matrix`` is the 3x3 matrix row-major.
ROTATION_SIZES: dict[str, int] = {
    "quat_xyzw": 4,
    "quat_wxyz": 4,
    "rotvec": 3,
    **{f"euler_{o}_{kind}": 3 for o in EULER_ORDERS for kind in ("extrinsic", "intrinsic")},
    "rot6d": 6,
    "matrix": 9,
}
ROTATION_REPRESENTATIONS: tuple[str, ...] = tuple(ROTATION_SIZES)
#: Angle units of the representations that hold angles (Euler angles, rotation vectors).
ANGLE_UNITS: dict[str, float] = {"rad": 1.0, "deg": float(np.pi / 180.0)}


def has_angles(representation: str) -> bool:
    """Whether ``representation`` holds angles (so a unit ``rad``/``deg`` applies)."""
    return representation == "rotvec" or representation.startswith("euler_")


def _euler_seq(representation: str) -> str:
    _, order, kind = representation.split("_")
    return order if kind == "extrinsic" else order.upper()


def _check_representation(representation: str, unit: str) -> None:
    from xembody.errors import check_choice

    check_choice("rotation representation", representation, ROTATION_REPRESENTATIONS)
    check_choice("angle unit", unit, tuple(ANGLE_UNITS))


def encode_rotation(R: np.ndarray, representation: str, unit: str = "rad") -> np.ndarray:
    """Values ``(..., ROTATION_SIZES[representation])`` of rotations ``R  # (..., 3, 3)``.

    Quaternions come with ``w >= 0`` (scipy's canonical sign); angles in ``unit``.
    """
    _check_representation(representation, unit)
    R = np.asarray(R, dtype=np.float64)
    if representation == "matrix":
        return R.reshape(*R.shape[:-2], 9).copy()
    if representation == "rot6d":
        return R[..., :2, :].reshape(*R.shape[:-2], 6).copy()
    r = Rotation.from_matrix(R, assume_valid=True)
    if representation in ("quat_xyzw", "quat_wxyz"):
        q = np.asarray(r.as_quat(canonical=True))
        return q if representation == "quat_xyzw" else np.roll(q, 1, axis=-1)
    if representation == "rotvec":
        out = np.asarray(r.as_rotvec())
    else:
        out = np.asarray(r.as_euler(_euler_seq(representation), suppress_warnings=True))
    return out / ANGLE_UNITS[unit]


def decode_rotation(values: np.ndarray, representation: str, unit: str = "rad") -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of ``values`` in ``representation`` (inverse of
    :func:`encode_rotation`). Quaternions are normalized, a 6-D value is orthonormalized
    (Gram-Schmidt) and a matrix is projected onto the nearest rotation (scipy)."""
    _check_representation(representation, unit)
    v = np.asarray(values, dtype=np.float64)
    size = ROTATION_SIZES[representation]
    if v.shape[-1:] != (size,):
        from xembody.errors import RecordingError

        raise RecordingError(
            f"{representation}: expected {size} values per rotation, found shape {v.shape}"
        )
    lead = v.shape[:-1]
    if representation == "matrix":
        flat = Rotation.from_matrix(v.reshape(-1, 3, 3)).as_matrix()
        return np.asarray(flat).reshape(*lead, 3, 3)
    if representation == "rot6d":
        a, b = v[..., :3], v[..., 3:]
        r0 = a / np.linalg.norm(a, axis=-1, keepdims=True)
        b = b - np.sum(r0 * b, axis=-1, keepdims=True) * r0
        r1 = b / np.linalg.norm(b, axis=-1, keepdims=True)
        return np.stack([r0, r1, np.cross(r0, r1)], axis=-2)
    if representation in ("quat_xyzw", "quat_wxyz"):
        q = v if representation == "quat_xyzw" else np.roll(v, -1, axis=-1)
        return quat_xyzw_to_matrix(q)
    angles = v * ANGLE_UNITS[unit]
    if representation == "rotvec":
        return rotvec_to_matrix(angles)
    return np.asarray(Rotation.from_euler(_euler_seq(representation), angles).as_matrix())


__all__ = [
    "ANGLE_UNITS",
    "EULER_ORDERS",
    "Q_REF_XYZW",
    "ROTATION_REPRESENTATIONS",
    "ROTATION_SIZES",
    "angle_between",
    "canonical_quat_xyzw",
    "decode_rotation",
    "encode_rotation",
    "has_angles",
    "hemisphere_quat_xyzw",
    "matrix_to_quat_xyzw",
    "matrix_to_rotvec",
    "matrix_to_rpy",
    "quat_angle_between",
    "quat_conjugate",
    "quat_multiply",
    "quat_slerp",
    "quat_to_rotvec",
    "quat_to_rpy",
    "quat_xyzw_to_matrix",
    "rotation_angle",
    "rotvec_to_matrix",
    "rotvec_to_quat",
    "rpy_to_matrix",
]
