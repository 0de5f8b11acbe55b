"""Rigid transforms stored in configs: a translation and an xyzw quaternion, as 4x4 on demand."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from xembody.errors import ConfigError


def quat_xyzw_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` from unit quaternions ``(..., 4)`` in xyzw order."""
    q = np.asarray(q, dtype=np.float64)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty((*q.shape[:-1], 3, 3), dtype=np.float64)
    out[..., 0, 0] = 1 - 2 * (y * y + z * z)
    out[..., 0, 1] = 2 * (x * y - z * w)
    out[..., 0, 2] = 2 * (x * z + y * w)
    out[..., 1, 0] = 2 * (x * y + z * w)
    out[..., 1, 1] = 1 - 2 * (x * x + z * z)
    out[..., 1, 2] = 2 * (y * z - x * w)
    out[..., 2, 0] = 2 * (x * z - y * w)
    out[..., 2, 1] = 2 * (y * z + x * w)
    out[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return out


def matrix_to_quat_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit xyzw quaternions ``(..., 4)`` with ``qw >= 0`` from rotation matrices ``(..., 3, 3)``.

    Vectorized Shepperd's method: numerically stable for every rotation, no per-element loop.
    """
    R = np.asarray(R, dtype=np.float64)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    trace = m00 + m11 + m22
    cand = np.stack(
        [
            np.stack(
                [
                    R[..., 2, 1] - R[..., 1, 2],
                    R[..., 0, 2] - R[..., 2, 0],
                    R[..., 1, 0] - R[..., 0, 1],
                    1 + trace,
                ],
                axis=-1,
            ),
            np.stack(
                [
                    1 + m00 - m11 - m22,
                    R[..., 0, 1] + R[..., 1, 0],
                    R[..., 0, 2] + R[..., 2, 0],
                    R[..., 2, 1] - R[..., 1, 2],
                ],
                axis=-1,
            ),
            np.stack(
                [
                    R[..., 0, 1] + R[..., 1, 0],
                    1 - m00 + m11 - m22,
                    R[..., 1, 2] + R[..., 2, 1],
                    R[..., 0, 2] - R[..., 2, 0],
                ],
                axis=-1,
            ),
            np.stack(
                [
                    R[..., 0, 2] + R[..., 2, 0],
                    R[..., 1, 2] + R[..., 2, 1],
                    1 - m00 - m11 + m22,
                    R[..., 1, 0] - R[..., 0, 1],
                ],
                axis=-1,
            ),
        ],
        axis=-2,
    )  # (..., 4 candidates, 4)
    pivots = np.stack([trace, m00, m11, m22], axis=-1)
    best = np.argmax(pivots, axis=-1)
    q = np.take_along_axis(cand, best[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0, -q, q)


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

__all__ = ["IDENTITY", "Transform", "matrix_to_quat_xyzw", "quat_xyzw_to_matrix"]
