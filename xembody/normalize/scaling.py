"""Fixed-bound scaling of the 7-D common action (docs/conventions.md, "7-D common action").

``scaled = raw / bound`` per dimension with ``bound = 0.05 m`` for ``dx, dy, dz`` and ``0.5 rad``
for ``droll, dpitch, dyaw``; motion dimensions are clipped to ``[-1, 1]`` and the gripper opening
(already in ``[0, 1]``, 1 = open) is kept as is, clipped to ``[0, 1]``. Fixed bounds, not data
statistics: one physical motion is one number on every robot. The bounds and the rotation encoding
go into dataset metadata via :meth:`ActionScaler.metadata`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from xembody.errors import ConfigError
from xembody.normalize._checks import check_rotation, float_array
from xembody.robots.config import ACTION_DIMS

#: |scaled value| above this, before clipping, counts as an outlier (a likely recording fault).
OUTLIER_THRESHOLD = 2.0
#: The declared action bounds (docs/conventions.md): one unit of stored action is this much
#: motion per step.
TRANSLATION_BOUND_M = 0.05
ROTATION_BOUND_RAD = 0.5


@dataclass(frozen=True)
class ScaleResult:
    """Output of :meth:`ActionScaler.scale`.

    ``scaled`` ``(..., 7)`` (dtype of the input, float32 or float64); ``clipped_count`` ``(7,)``
    int64: entries clipped per dimension; ``outlier_count`` ``(7,)`` int64: entries whose scaled
    magnitude exceeded :data:`OUTLIER_THRESHOLD` (2.0) before clipping (gripper: outside [0, 1]).
    """

    scaled: np.ndarray
    clipped_count: np.ndarray
    outlier_count: np.ndarray


@dataclass(frozen=True)
class ActionScaler:
    """Maps raw common actions (metres, radians, opening) to the stored ``[-1, 1]`` action."""

    translation_bound: float = TRANSLATION_BOUND_M
    rotation_bound: float = ROTATION_BOUND_RAD
    rotation: str = "rpy"

    def __post_init__(self) -> None:
        for attr in ("translation_bound", "rotation_bound"):
            value = float(getattr(self, attr))
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{attr}: expected a positive number, found {value!r}")
            object.__setattr__(self, attr, value)
        check_rotation(self.rotation)

    @property
    def bounds(self) -> np.ndarray:
        """Per-dimension divisor ``(7,)``: raw value that maps to 1.0 (gripper: 1.0)."""
        t, r = self.translation_bound, self.rotation_bound
        return np.array([t, t, t, r, r, r, 1.0], dtype=np.float64)

    def scale(self, actions: np.ndarray) -> ScaleResult:
        """Scale and clip raw actions ``(..., 7)``; see :class:`ScaleResult`."""
        arr = float_array(actions, "actions", (7,))
        dtype = np.asarray(actions).dtype if np.asarray(actions).dtype == np.float32 else np.float64
        x = arr / self.bounds
        flat = x.reshape(-1, 7)
        motion, grip = flat[:, :6], flat[:, 6]
        clipped = np.zeros(7, dtype=np.int64)
        outliers = np.zeros(7, dtype=np.int64)
        clipped[:6] = np.count_nonzero(np.abs(motion) > 1.0, axis=0)
        outliers[:6] = np.count_nonzero(np.abs(motion) > OUTLIER_THRESHOLD, axis=0)
        clipped[6] = outliers[6] = np.count_nonzero((grip < 0.0) | (grip > 1.0))
        out = np.empty_like(x)
        out[..., :6] = np.clip(x[..., :6], -1.0, 1.0)
        out[..., 6] = np.clip(x[..., 6], 0.0, 1.0)
        return ScaleResult(out.astype(dtype), clipped, outliers)

    def unscale(self, scaled: np.ndarray) -> np.ndarray:
        """Raw actions ``(..., 7)`` float64 (metres, radians, opening) from scaled ones."""
        return float_array(scaled, "scaled", (7,)) * self.bounds

    def metadata(self) -> dict[str, Any]:
        """JSON-ready description of the stored action for dataset metadata."""
        return {
            "dims": list(ACTION_DIMS),
            "frame": "canonical base frame; TCP pose deltas",
            "translation": "p[t+1] - p[t]",
            "rotation": "R[t+1] @ R[t].T",
            "rotation_encoding": (
                "extrinsic xyz euler (roll, pitch, yaw)"
                if self.rotation == "rpy"
                else "axis-angle rotation vector"
            ),
            "rotation_encoding_key": self.rotation,
            "translation_bound_m": self.translation_bound,
            "rotation_bound_rad": self.rotation_bound,
            "scale": self.bounds.tolist(),
            "motion_clip": [-1.0, 1.0],
            "gripper": "target opening in [0, 1], 1 = open, 0 = closed (not scaled)",
            "gripper_clip": [0.0, 1.0],
        }


__all__ = [
    "OUTLIER_THRESHOLD",
    "ROTATION_BOUND_RAD",
    "TRANSLATION_BOUND_M",
    "ActionScaler",
    "ScaleResult",
]
