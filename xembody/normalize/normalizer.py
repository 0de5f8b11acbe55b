"""Applying dataset statistics to actions or states for training code (numpy or torch).

Two modes: ``"mean_std"``: ``(x - mean) / std``; ``"bounds"``: ``2 (x - q01) / (q99 - q01) - 1``
(Octo's ``BOUNDS``; maps the 1st..99th percentile to [-1, 1]). Only dimensions where ``mask`` is
True are changed; by default the gripper (last) dimension is left as is, since the gripper action
is already an opening in [0, 1] and the state's width is in metres. A denominator below ``1e-8``
(a constant dimension) is replaced by 1 so that constant dimensions are shifted, not blown up.
``unnormalize(normalize(x)) == x`` to rounding. Works on numpy arrays and torch tensors (same
dtype and device out as in), for any leading batch shape ``(..., D)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from xembody.errors import ConfigError, check_choice
from xembody.normalize.statistics import DatasetStatistics, FeatureStatistics

MODES: tuple[str, ...] = ("mean_std", "bounds")
FEATURES: tuple[str, ...] = ("action", "state")
_TINY = 1e-8


def _is_torch(x: Any) -> bool:
    return type(x).__module__.split(".")[0] == "torch"


@dataclass(frozen=True, eq=False)
class Normalizer:
    """Affine per-dimension normalization ``y = (x - offset) / scale`` on the masked dims.

    ``offset``, ``scale``, ``mask``: ``(D,)`` arrays (build with :meth:`from_statistics`).
    """

    offset: np.ndarray
    scale: np.ndarray
    mask: np.ndarray
    mode: str = "mean_std"

    def __post_init__(self) -> None:
        off = np.asarray(self.offset, dtype=np.float64).reshape(-1)
        sc = np.asarray(self.scale, dtype=np.float64).reshape(-1)
        mask = np.asarray(self.mask, dtype=bool).reshape(-1)
        if not (off.shape == sc.shape == mask.shape):
            raise ConfigError(
                f"Normalizer: expected offset, scale and mask of one length, found "
                f"{off.shape[0]}, {sc.shape[0]} and {mask.shape[0]}"
            )
        sc = np.where(np.abs(sc) < _TINY, 1.0, sc)
        for name, arr in (("offset", off), ("scale", sc), ("mask", mask)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def dim(self) -> int:
        return int(self.offset.shape[0])

    @classmethod
    def from_feature(
        cls,
        stats: FeatureStatistics,
        *,
        mode: str = "mean_std",
        mask: Sequence[bool] | np.ndarray | None = None,
    ) -> Normalizer:
        check_choice("mode", mode, MODES)
        dim = len(stats.mean)
        m = np.ones(dim, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if mask is None:
            m[-1] = False
        if m.shape != (dim,):
            raise ConfigError(f"mask: expected {dim} booleans, found shape {m.shape}")
        if mode == "mean_std":
            return cls(np.array(stats.mean), np.array(stats.std), m, mode)
        lo, hi = np.array(stats.q01), np.array(stats.q99)
        return cls((hi + lo) / 2.0, (hi - lo) / 2.0, m, mode)

    @classmethod
    def from_statistics(
        cls,
        stats: DatasetStatistics,
        embodiment: str = "all",
        feature: str = "action",
        *,
        mode: str = "mean_std",
        mask: Sequence[bool] | np.ndarray | None = None,
    ) -> Normalizer:
        """Normalizer for ``feature`` (``"action"``/``"state"``) of ``embodiment`` (``"all"``)."""
        check_choice("feature", feature, FEATURES)
        entry = stats[embodiment]
        return cls.from_feature(getattr(entry, feature), mode=mode, mask=mask)

    def _params(self, x: Any) -> tuple[Any, Any, Any]:
        if x.shape[-1] != self.dim:
            raise ConfigError(f"x: expected shape (..., {self.dim}), found {tuple(x.shape)}")
        if _is_torch(x):
            import torch

            dtype = x.dtype if x.is_floating_point() else torch.float32
            kw = {"dtype": dtype, "device": x.device}
            return (
                torch.tensor(self.offset.copy(), **kw),
                torch.tensor(self.scale.copy(), **kw),
                torch.tensor(self.mask.copy(), device=x.device),
            )
        return self.offset, self.scale, self.mask

    def normalize(self, x: Any) -> Any:
        """Normalized ``x  # (..., D)`` (numpy array or torch tensor)."""
        if _is_torch(x):
            off, sc, m = self._params(x)
            xf = x if x.is_floating_point() else x.float()
            import torch

            return torch.where(m, (xf - off) / sc, xf)
        arr = np.asarray(x)
        off, sc, m = self._params(arr)
        dtype = arr.dtype if arr.dtype in (np.float32, np.float64) else np.float64
        return np.where(m, (arr - off) / sc, arr).astype(dtype, copy=False)

    def unnormalize(self, y: Any) -> Any:
        """Inverse of :meth:`normalize`."""
        if _is_torch(y):
            off, sc, m = self._params(y)
            yf = y if y.is_floating_point() else y.float()
            import torch

            return torch.where(m, yf * sc + off, yf)
        arr = np.asarray(y)
        off, sc, m = self._params(arr)
        dtype = arr.dtype if arr.dtype in (np.float32, np.float64) else np.float64
        return np.where(m, arr * sc + off, arr).astype(dtype, copy=False)


__all__ = ["FEATURES", "MODES", "Normalizer"]
