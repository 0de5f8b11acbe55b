"""Rigid transforms stored in configs, and the matrix-level rotation conversions.

The conversions are thin wrappers over :class:`scipy.spatial.transform.Rotation` (the one rotation
implementation), fixing xembody's conventions: quaternions are xyzw (scalar last), roll-pitch-yaw
is extrinsic x-y-z (:data:`EULER_SEQ`), rotation vectors are ``angle * unit_axis``. They live here,
in the first stage, because robots/ needs them (URDF origins, IK errors, the MJCF exporter) and
may not import later stages; :mod:`xembody.normalize.rotations` re-exports them next to the
quaternion-level conversions and the sign rules.

A :class:`Transform` is a translation and an xyzw quaternion, as a 4x4 matrix on demand.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from xembody.errors import ConfigError

#: Euler sequence of every roll-pitch-yaw triple in xembody: scipy's lowercase ``"xyz"`` is
#: *extrinsic* x-y-z (roll about the fixed x axis, then pitch about fixed y, then yaw about fixed
#: z), i.e. ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``: URDF ``<origin rpy>`` and the action's
#: ``droll, dpitch, dyaw`` (docs/conventions.md, "7-D common action").
EULER_SEQ = "xyz"


def quat_xyzw_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` from quaternions ``(..., 4)`` in xyzw order.

    Quaternions are normalized first; a zero or non-finite one gives a NaN matrix.
    """
    q = np.asarray(q, dtype=np.float64)
    norm = np.linalg.norm(q, axis=-1)
    ok = np.isfinite(norm) & (norm > 0)
    if ok.all():
        return np.asarray(Rotation.from_quat(q).as_matrix())
    out = np.asarray(Rotation.from_quat(np.where(ok[..., None], q, _Q_IDENTITY)).as_matrix())
    out[~ok] = np.nan
    return out


def matrix_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit xyzw quaternions ``(..., 4)`` with ``qw >= 0`` from rotation matrices ``(..., 3, 3)``.

    ``R`` is taken as a rotation (scipy's ``assume_valid``: no re-orthonormalization, which every
    caller's matrices need not: FK and checked poses are orthonormal to float64 rounding). The sign
    is scipy's canonical one: ``qw >= 0``, and where ``qw == 0`` the first non-zero component > 0.
    """
    R = np.asarray(R, dtype=np.float64)
    return np.asarray(Rotation.from_matrix(R, assume_valid=True).as_quat(canonical=True))


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` from roll-pitch-yaw ``(..., 3)`` (:data:`EULER_SEQ`)."""
    return np.asarray(Rotation.from_euler(EULER_SEQ, np.asarray(rpy, np.float64)).as_matrix())


def matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw ``(..., 3)`` (:data:`EULER_SEQ`) of rotation matrices ``(..., 3, 3)``.

    Angles lie in ``[-pi, pi]`` with pitch in ``[-pi/2, pi/2]``. In gimbal lock (pitch = +-pi/2)
    only roll -+ yaw is defined: yaw is set to 0 and the rotation is still reproduced exactly.
    """
    R = np.asarray(R, dtype=np.float64)
    r = Rotation.from_matrix(R, assume_valid=True)
    return np.asarray(r.as_euler(EULER_SEQ, suppress_warnings=True))


def rotvec_to_matrix(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` from rotation vectors ``angle * unit_axis  # (..., 3)``."""
    return np.asarray(Rotation.from_rotvec(np.asarray(rotvec, np.float64)).as_matrix())


def matrix_to_rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(..., 3)`` (angle in ``[0, pi]``) of rotation matrices ``(..., 3, 3)``."""
    R = np.asarray(R, dtype=np.float64)
    return np.asarray(Rotation.from_matrix(R, assume_valid=True).as_rotvec())


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Angles in radians ``(...)``, in ``[0, pi]``, of rotation matrices ``(..., 3, 3)``."""
    R = np.asarray(R, dtype=np.float64)
    return np.asarray(Rotation.from_matrix(R, assume_valid=True).magnitude())


def angle_between(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Geodesic angle in radians ``(...)``, in ``[0, pi]``, between rotations
    ``R_a, R_b  # (..., 3, 3)``: the angle of ``R_a^T R_b``."""
    return rotation_angle(np.einsum("...ji,...jk->...ik", R_a, R_b))


_Q_IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Transform:
    """A fixed rigid transform ``T_a_b``: translation in metres, rotation as xyzw quaternion."""

    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quaternion_xyzw: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    _matrix: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = tuple(float(v) for v in self.translation)
        q = tuple(float(v) for v in self.quaternion_xyzw)
        if len(t) != 3 or not all(math.isfinite(v) for v in t):
            raise ConfigError(f"translation: expected 3 finite numbers, found {self.translation!r}")
        if len(q) != 4 or not all(math.isfinite(v) for v in q):
            raise ConfigError(
                f"quaternion_xyzw: expected 4 finite numbers, found {self.quaternion_xyzw!r}"
            )
        norm = math.sqrt(sum(v * v for v in q))
        if abs(norm - 1.0) > 1e-6:
            raise ConfigError(f"quaternion_xyzw: expected unit norm, found norm {norm:.6g}")
        object.__setattr__(self, "translation", t)
        object.__setattr__(self, "quaternion_xyzw", q)
        T = np.eye(4)
        T[:3, :3] = quat_xyzw_to_matrix(np.array(q))
        T[:3, 3] = t
        T.setflags(write=False)
        object.__setattr__(self, "_matrix", T)

    @property
    def matrix(self) -> np.ndarray:
        """The 4x4 homogeneous matrix (read-only, float64)."""
        return self._matrix

    @classmethod
    def from_matrix(cls, T: np.ndarray) -> Transform:
        T = np.asarray(T, dtype=np.float64)
        if T.shape != (4, 4):
            raise ConfigError(f"transform: expected a 4x4 matrix, found shape {T.shape}")
        q = matrix_to_quat_xyzw(T[:3, :3])
        return cls(tuple(T[:3, 3].tolist()), tuple(q.tolist()))  # type: ignore[arg-type]

    @classmethod
    def from_dict(cls, data: Any) -> Transform:
        if not isinstance(data, dict):
            raise ConfigError(
                f"expected an object with 'translation' and 'quaternion_xyzw', found {data!r}"
            )
        unknown = set(data) - {"translation", "quaternion_xyzw"}
        if unknown:
            raise ConfigError(
                f"unknown keys {sorted(unknown)}; expected translation, quaternion_xyzw"
            )
        return cls(
            tuple(data.get("translation", (0.0, 0.0, 0.0))),  # type: ignore[arg-type]
            tuple(data.get("quaternion_xyzw", (0.0, 0.0, 0.0, 1.0))),  # type: ignore[arg-type]
        )

    def to_dict(self) -> dict[str, list[float]]:
        return {
            "translation": [round(v, 12) for v in self.translation],
            "quaternion_xyzw": [round(v, 12) for v in self.quaternion_xyzw],
        }

    def inverse(self) -> Transform:
        T = self.matrix
        inv = np.eye(4)
        inv[:3, :3] = T[:3, :3].T
        inv[:3, 3] = -T[:3, :3].T @ T[:3, 3]
        return Transform.from_matrix(inv)


IDENTITY = Transform()

__all__ = [
    "EULER_SEQ",
    "IDENTITY",
    "Transform",
    "angle_between",
    "matrix_to_quat_xyzw",
    "matrix_to_rotvec",
    "matrix_to_rpy",
    "quat_xyzw_to_matrix",
    "rotation_angle",
    "rotvec_to_matrix",
    "rpy_to_matrix",
]
