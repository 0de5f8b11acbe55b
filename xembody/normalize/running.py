"""Streaming statistics of a feature: exact moments and bounded-error quantiles, mergeable.

:class:`RunningStatistics` summarizes a stream of ``(N, D)`` arrays:

- count, mean and (population, ``ddof=0``) standard deviation exact up to float64 rounding: each
  batch's mean and centred sum of squares are computed in two passes and merged with Chan et al.'s
  parallel update (Welford for batches);
- min and max exact;
- quantiles from a per-dimension histogram of at most ``bins`` bins of width ``w = 2**e``, aligned
  at 0 (bin ``j`` covers ``[j*w, (j+1)*w)``). ``e`` is the smallest exponent at which every value
  seen fits into ``bins`` bins; when new data or a merge widens the range the histogram is
  coarsened by whole powers of two (exact: bins nest). **Error bound**: for every ``q``,
  ``|quantile(q) - numpy.quantile(x, q)| <= w`` (numpy's default ``"linear"`` method), and
  ``w < 2 * (max - min) / (bins - 2)`` (or ``w`` is below float64 resolution of the data).
  :meth:`RunningStatistics.quantile_error_bound` returns ``w`` per dimension.

Why: each order statistic is located in its bin exactly by the cumulative counts and estimated
inside the bin, so it is off by less than ``w``; numpy's value interpolates two order statistics,
and the estimate interpolates the two estimates with the same weights.

The statistics file built from them (:class:`~xembody.normalize.statistics.DatasetStatistics`) is
:mod:`xembody.normalize.statistics`.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence

import numpy as np

from xembody.errors import ConfigError, DatasetError
from xembody.normalize._checks import float_array

DEFAULT_BINS = 8192
_MIN_EXPONENT = -1074


def _fit_exponent(lo_idx: int, hi_idx: int, e: int, bins: int) -> tuple[int, int, int]:
    """Smallest ``e' >= e`` at which absolute bins ``lo_idx..hi_idx`` (at ``e``) fit in ``bins``."""
    while hi_idx - lo_idx + 1 > bins:
        e += 1
        lo_idx >>= 1
        hi_idx >>= 1
    return e, lo_idx, hi_idx


class _Histogram:
    """One dimension's power-of-two histogram (see the module docstring)."""

    __slots__ = ("bins", "counts", "e", "offset")

    def __init__(self, bins: int) -> None:
        self.bins = bins
        self.e: int | None = None  # bin width 2**e
        self.offset = 0  # absolute index of counts[0]
        self.counts = np.zeros(0, dtype=np.int64)

    def _occupied(self) -> tuple[np.ndarray, np.ndarray]:
        nz = np.flatnonzero(self.counts)
        return nz + self.offset, self.counts[nz]

    def _rebuild(self, e: int, lo: int, idx: np.ndarray, cnt: np.ndarray) -> None:
        counts = np.zeros(self.bins, dtype=np.int64)
        np.add.at(counts, idx - lo, cnt)
        self.e, self.offset, self.counts = e, lo, counts

    def _add_indexed(self, e_new: int, idx_new: np.ndarray, cnt_new: np.ndarray) -> None:
        """Add absolute bin indices ``idx_new`` (at exponent ``e_new``) with counts ``cnt_new``."""
        if self.e is None:
            e = e_new
            idx_old = np.zeros(0, dtype=np.int64)
            cnt_old = idx_old
        else:
            e = max(self.e, e_new)
            idx_old, cnt_old = self._occupied()
            idx_old = idx_old >> (e - self.e)
        idx_new = idx_new >> (e - e_new)
        idx = np.concatenate([idx_old, idx_new])
        cnt = np.concatenate([cnt_old, cnt_new])
        lo, hi = int(idx.min()), int(idx.max())
        e_fit, lo_fit, _ = _fit_exponent(lo, hi, e, self.bins)
        idx = idx >> (e_fit - e)
        if (
            self.e is not None
            and e_fit == self.e
            and lo_fit >= self.offset
            and int(idx.max()) < self.offset + self.bins
        ):
            np.add.at(self.counts, idx_new - self.offset, cnt_new)  # fast path: same grid
            return
        self._rebuild(e_fit, lo_fit, idx, cnt)

    def add(self, values: np.ndarray) -> None:
        vmax = float(np.max(np.abs(values)))
        span = float(np.max(values) - np.min(values))
        # start fine enough for the span, but keep indices within int64 (<= 2**62)
        e_floor = max(_MIN_EXPONENT, (math.frexp(vmax)[1] if vmax > 0 else _MIN_EXPONENT) - 60)
        e = e_floor
        if span > 0:
            e = max(e, math.frexp(span / (self.bins - 2))[1] - 1)
        if self.e is not None:
            e = max(e, self.e)
        idx = np.floor(np.ldexp(values, -e)).astype(np.int64)
        uniq, cnt = np.unique(idx, return_counts=True)
        self._add_indexed(e, uniq, cnt.astype(np.int64))

    def merge(self, other: _Histogram) -> None:
        if other.e is None:
            return
        idx, cnt = other._occupied()
        self._add_indexed(other.e, idx, cnt)

    @property
    def width(self) -> float:
        return math.ldexp(1.0, self.e) if self.e is not None else math.nan

    def order_statistics(self, k: np.ndarray, vmin: float, vmax: float) -> np.ndarray:
        """Estimates of the ``k``-th smallest values (0-based), each within one bin width."""
        cum = np.cumsum(self.counts)
        b = np.searchsorted(cum, k, side="right")
        below = cum[b] - self.counts[b]
        w = self.width
        lo = (self.offset + b).astype(np.float64) * w
        est = lo + (k - below + 0.5) / self.counts[b] * w
        return np.clip(est, vmin, vmax)


class RunningStatistics:
    """Streaming summary of ``(N, D)`` arrays (see the module docstring)."""

    def __init__(self, dim: int, *, bins: int = DEFAULT_BINS) -> None:
        if int(dim) < 1:
            raise ConfigError(f"dim: expected a positive integer, found {dim!r}")
        if int(bins) < 16:
            raise ConfigError(f"bins: expected an integer >= 16, found {bins!r}")
        self.dim = int(dim)
        self.bins = int(bins)
        self.count = 0
        self._mean = np.zeros(self.dim)
        self._m2 = np.zeros(self.dim)
        self._min = np.full(self.dim, np.inf)
        self._max = np.full(self.dim, -np.inf)
        self._hist = [_Histogram(self.bins) for _ in range(self.dim)]

    def update(self, x: np.ndarray, name: str = "x") -> None:
        """Add rows ``x  # (N, D)`` (float; finite)."""
        arr = float_array(x, name, (self.dim,))
        arr = arr.reshape(-1, self.dim)
        n_b = arr.shape[0]
        if n_b == 0:
            return
        mean_b = arr.mean(axis=0)
        m2_b = np.sum((arr - mean_b) ** 2, axis=0)
        self._combine(n_b, mean_b, m2_b, arr.min(axis=0), arr.max(axis=0))
        for d in range(self.dim):
            self._hist[d].add(arr[:, d])

    def _combine(
        self, n_b: int, mean_b: np.ndarray, m2_b: np.ndarray, min_b: np.ndarray, max_b: np.ndarray
    ) -> None:
        n_a = self.count
        n = n_a + n_b
        delta = mean_b - self._mean
        self._mean = self._mean + delta * (n_b / n)
        self._m2 = self._m2 + m2_b + delta**2 * (n_a * n_b / n)
        self.count = n
        self._min = np.minimum(self._min, min_b)
        self._max = np.maximum(self._max, max_b)

    def merge(self, other: RunningStatistics) -> None:
        """Fold ``other`` (same ``dim``) into this summary; exact, order-independent moments."""
        if other.dim != self.dim:
            raise ConfigError(f"merge: expected dim {self.dim}, found dim {other.dim}")
        if other.count == 0:
            return
        self._combine(other.count, other._mean, other._m2, other._min, other._max)
        for mine, theirs in zip(self._hist, other._hist, strict=True):
            mine.merge(theirs)

    def copy(self) -> RunningStatistics:
        return copy.deepcopy(self)

    def _need_data(self) -> None:
        if self.count == 0:
            raise DatasetError("statistics: no data was added (count is 0)")

    def _stat(self, value: np.ndarray) -> np.ndarray:
        """A copy of the per-dimension statistic ``value``, once there is data."""
        self._need_data()
        return value.copy()

    @property
    def mean(self) -> np.ndarray:
        return self._stat(self._mean)

    @property
    def std(self) -> np.ndarray:
        """Population standard deviation (``ddof=0``, as ``numpy.std``)."""
        return np.sqrt(np.maximum(self._stat(self._m2) / self.count, 0.0))

    @property
    def min(self) -> np.ndarray:
        return self._stat(self._min)

    @property
    def max(self) -> np.ndarray:
        return self._stat(self._max)

    def quantile_error_bound(self) -> np.ndarray:
        """Per-dimension bound ``(D,)`` on ``|quantile(q) - numpy.quantile(x, q)|``: the bin width."""
        self._need_data()
        return np.array([h.width for h in self._hist])

    def quantile(self, q: float | Sequence[float] | np.ndarray) -> np.ndarray:
        """Quantiles ``(D,)`` for scalar ``q``, ``(len(q), D)`` for a sequence (``q`` in [0, 1])."""
        self._need_data()
        qs = np.atleast_1d(np.asarray(q, dtype=np.float64))
        if np.any((qs < 0) | (qs > 1)) or not np.all(np.isfinite(qs)):
            raise ConfigError(f"q: expected quantile levels in [0, 1], found {qs.tolist()}")
        h = (self.count - 1) * qs
        j = np.floor(h).astype(np.int64)
        g = h - j
        j1 = np.minimum(j + 1, self.count - 1)
        out = np.empty((qs.shape[0], self.dim))
        for d, hist in enumerate(self._hist):
            lo = hist.order_statistics(j, self._min[d], self._max[d])
            hi = hist.order_statistics(j1, self._min[d], self._max[d])
            out[:, d] = lo + g * (hi - lo)
        return out[0] if np.ndim(q) == 0 else out


__all__ = ["DEFAULT_BINS", "RunningStatistics"]
