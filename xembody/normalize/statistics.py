"""Streaming dataset statistics: exact moments and bounded-error quantiles, mergeable.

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

:class:`StatisticsAccumulator` keeps one action and one state summary per embodiment; pooled
statistics are the exact merge of all of them. :class:`DatasetStatistics` is the finished,
JSON-serializable result (``xembody_statistics.json``, docs/conventions.md).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from xembody.errors import DatasetError, RecordingError, UsageError
from xembody.normalize._checks import float_array

SCHEMA = 1
_FIELDS = ("mean", "std", "min", "max", "q01", "q99", "quantile_error_bound")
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
            raise UsageError(f"dim: expected a positive integer, found {dim!r}")
        if int(bins) < 16:
            raise UsageError(f"bins: expected an integer >= 16, found {bins!r}")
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
            raise UsageError(f"merge: expected dim {self.dim}, found dim {other.dim}")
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
            raise UsageError(f"q: expected quantile levels in [0, 1], found {qs.tolist()}")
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

    def summary(self) -> FeatureStatistics:
        q01, q99 = self.quantile([0.01, 0.99])
        return FeatureStatistics(
            mean=tuple(self.mean.tolist()),
            std=tuple(self.std.tolist()),
            min=tuple(self.min.tolist()),
            max=tuple(self.max.tolist()),
            q01=tuple(q01.tolist()),
            q99=tuple(q99.tolist()),
            quantile_error_bound=tuple(self.quantile_error_bound().tolist()),
            count=self.count,
        )


def _floats(data: Mapping[str, Any], key: str, where: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in data[key])
    except KeyError:
        raise DatasetError(f"{where}: missing field {key!r}") from None
    except (TypeError, ValueError):
        raise DatasetError(
            f"{where}.{key}: expected a list of numbers, found {data[key]!r}"
        ) from None
    return values


@dataclass(frozen=True)
class FeatureStatistics:
    """Per-dimension statistics of one feature (``action`` or ``state``); tuples of length D."""

    mean: tuple[float, ...]
    std: tuple[float, ...]
    min: tuple[float, ...]
    max: tuple[float, ...]
    q01: tuple[float, ...]
    q99: tuple[float, ...]
    quantile_error_bound: tuple[float, ...]
    count: int
    #: action only: true for a dimension the embodiment commands (registry ``action_mask``); in
    #: the pooled entry, true where any embodiment does (Octo's ``mask``). ``None``: not recorded.
    mask: tuple[bool, ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "mean": list(self.mean),
            "std": list(self.std),
            "min": list(self.min),
            "max": list(self.max),
            "q01": list(self.q01),
            "q99": list(self.q99),
            "p01": list(self.q01),
            "p99": list(self.q99),
            "quantile_error_bound": list(self.quantile_error_bound),
            "count": self.count,
        }
        if self.mask is not None:
            out["mask"] = [bool(m) for m in self.mask]
        return out

    @classmethod
    def from_dict(cls, data: Any, where: str) -> FeatureStatistics:
        if not isinstance(data, Mapping):
            raise DatasetError(f"{where}: expected an object, found {type(data).__name__}")
        values = {
            k: _floats(data, k, where)
            for k in ("mean", "std", "min", "max", "q01", "q99", "quantile_error_bound")
        }
        dims = {len(v) for v in values.values()}
        if len(dims) != 1:
            raise DatasetError(
                f"{where}: expected lists of one length, found lengths {sorted(dims)}"
            )
        mask = data.get("mask")
        if mask is not None and (
            not isinstance(mask, list)
            or len(mask) != dims.pop()
            or not all(isinstance(m, bool) for m in mask)
        ):
            raise DatasetError(f"{where}.mask: expected one boolean per dimension, found {mask!r}")
        return cls(
            **values,
            count=int(data.get("count", 0)),
            mask=None if mask is None else tuple(mask),
        )


@dataclass(frozen=True)
class EmbodimentStatistics:
    """Statistics of one embodiment (or of the pooled set)."""

    action: FeatureStatistics
    state: FeatureStatistics
    num_transitions: int
    num_trajectories: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "action": self.action.to_dict(),
            "state": self.state.to_dict(),
            "num_transitions": self.num_transitions,
            "num_trajectories": self.num_trajectories,
        }

    @classmethod
    def from_dict(cls, data: Any, where: str) -> EmbodimentStatistics:
        if not isinstance(data, Mapping):
            raise DatasetError(f"{where}: expected an object, found {type(data).__name__}")
        for key in ("action", "state", "num_transitions", "num_trajectories"):
            if key not in data:
                raise DatasetError(f"{where}: missing field {key!r}")
        return cls(
            action=FeatureStatistics.from_dict(data["action"], f"{where}.action"),
            state=FeatureStatistics.from_dict(data["state"], f"{where}.state"),
            num_transitions=int(data["num_transitions"]),
            num_trajectories=int(data["num_trajectories"]),
        )


POOLED = "all"


@dataclass(frozen=True)
class DatasetStatistics:
    """Per-embodiment and pooled statistics, as written to ``dataset_statistics.json``.

    JSON layout: ``{"schema": 1, "quantiles": {...}, "metadata": {...}, "embodiments": {name:
    E}, "all": E}`` where ``E = {"action": F, "state": F, "num_transitions": n,
    "num_trajectories": m}`` and ``F`` has ``mean, std, min, max, q01, q99, p01, p99`` (p01/p99
    duplicate q01/q99 under Octo's names), ``quantile_error_bound`` and ``count``. ``std`` is the
    population standard deviation.
    """

    embodiments: Mapping[str, EmbodimentStatistics]
    pooled: EmbodimentStatistics
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> EmbodimentStatistics:
        """Statistics of embodiment ``name``; ``"all"`` (or ``"pooled"``) gives the pooled set."""
        if name in (POOLED, "pooled"):
            return self.pooled
        try:
            return self.embodiments[name]
        except KeyError:
            from xembody.errors import UnknownEmbodimentError, closest

            valid = [*self.embodiments, POOLED]
            raise UnknownEmbodimentError(
                f"statistics: unknown embodiment {name!r}{closest(name, valid)}; "
                f"expected one of {valid}"
            ) from None

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "quantiles": {
                "method": "power-of-two histogram; numpy 'linear' quantile within "
                "quantile_error_bound",
                "levels": {"q01": 0.01, "q99": 0.99},
            },
            "metadata": dict(self.metadata),
            "embodiments": {k: v.to_dict() for k, v in sorted(self.embodiments.items())},
            POOLED: self.pooled.to_dict(),
        }

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False)

    @classmethod
    def from_dict(cls, data: Any, where: str = "dataset_statistics") -> DatasetStatistics:
        if not isinstance(data, Mapping):
            raise DatasetError(f"{where}: expected a JSON object, found {type(data).__name__}")
        if data.get("schema") != SCHEMA:
            raise DatasetError(f"{where}: expected schema {SCHEMA}, found {data.get('schema')!r}")
        for key in ("embodiments", POOLED):
            if key not in data:
                raise DatasetError(f"{where}: missing field {key!r}")
        emb = data["embodiments"]
        if not isinstance(emb, Mapping):
            raise DatasetError(f"{where}.embodiments: expected an object, found {emb!r}")
        return cls(
            embodiments={
                k: EmbodimentStatistics.from_dict(v, f"{where}.embodiments.{k}")
                for k, v in emb.items()
            },
            pooled=EmbodimentStatistics.from_dict(data[POOLED], f"{where}.{POOLED}"),
            metadata=dict(data.get("metadata", {})),
        )

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write JSON atomically (temp file in the same directory, then ``os.replace``)."""
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(self.to_json())
                fh.write("\n")
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return target

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> DatasetStatistics:
        return cls.from_dict(read_statistics_json(path), where=str(path))


def read_statistics_json(path: str | os.PathLike[str]) -> Any:
    """The parsed JSON of a statistics file, or :class:`DatasetError` naming the file."""
    p = Path(path)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise DatasetError(f"{p}: cannot read statistics ({exc})") from None
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{p}: not valid JSON ({exc})") from None


class StatisticsAccumulator:
    """Streams episodes into per-embodiment action/state summaries; pools them exactly.

    ``add_episode(embodiment, action, state, action_mask)`` with ``action  # (T_a, 7)`` (the
    stored, scaled actions, one per transition), ``state  # (T_s, 8)`` and the embodiment's
    ``action_mask  # (7,)`` (registry; default all true). ``merge`` folds in another accumulator
    (e.g. from a parallel worker). ``result()`` gives :class:`DatasetStatistics`.

    Masked action dimensions (``fetch``'s rotation: not commanded) are left out of the pooled
    action statistics: pooled dimension ``d`` summarizes only the embodiments whose mask has ``d``
    (all of them where none has). Each action entry records its ``mask``.
    """

    def __init__(
        self, *, action_dim: int = 7, state_dim: int = 8, bins: int = DEFAULT_BINS
    ) -> None:
        self.action_dim = int(action_dim)
        self.state_dim = int(state_dim)
        self.bins = int(bins)
        self._action: dict[str, RunningStatistics] = {}
        self._state: dict[str, RunningStatistics] = {}
        self._episodes: dict[str, int] = {}
        self._masks: dict[str, tuple[bool, ...]] = {}

    def _slot(self, embodiment: str) -> tuple[RunningStatistics, RunningStatistics]:
        if not isinstance(embodiment, str) or not embodiment or embodiment in (POOLED, "pooled"):
            raise UsageError(
                f"embodiment: expected a registry name other than {POOLED!r}, found {embodiment!r}"
            )
        if embodiment not in self._action:
            self._action[embodiment] = RunningStatistics(self.action_dim, bins=self.bins)
            self._state[embodiment] = RunningStatistics(self.state_dim, bins=self.bins)
            self._episodes[embodiment] = 0
        return self._action[embodiment], self._state[embodiment]

    def _set_mask(self, embodiment: str, action_mask: Sequence[bool] | None) -> None:
        mask = (True,) * self.action_dim if action_mask is None else tuple(map(bool, action_mask))
        if len(mask) != self.action_dim:
            raise UsageError(
                f"action_mask: expected {self.action_dim} booleans, found {len(mask)} "
                f"for {embodiment!r}"
            )
        known = self._masks.setdefault(embodiment, mask)
        if known != mask:
            raise UsageError(
                f"action_mask: embodiment {embodiment!r} has mask {list(known)}, found "
                f"{list(mask)} (one mask per embodiment)"
            )

    def add_episode(
        self,
        embodiment: str,
        action: np.ndarray,
        state: np.ndarray,
        action_mask: Sequence[bool] | None = None,
    ) -> None:
        a = float_array(action, "action", (self.action_dim,))
        s = float_array(state, "state", (self.state_dim,))
        if a.ndim != 2 or s.ndim != 2:
            raise RecordingError(
                f"add_episode: expected action (T, {self.action_dim}) and state "
                f"(T, {self.state_dim}), found {a.shape} and {s.shape}"
            )
        self._set_mask(embodiment, action_mask)
        acc_a, acc_s = self._slot(embodiment)
        acc_a.update(a, "action")
        acc_s.update(s, "state")
        self._episodes[embodiment] += 1

    def merge(self, other: StatisticsAccumulator) -> None:
        if (other.action_dim, other.state_dim) != (self.action_dim, self.state_dim):
            raise UsageError(
                f"merge: expected dims ({self.action_dim}, {self.state_dim}), found "
                f"({other.action_dim}, {other.state_dim})"
            )
        for name in other._action:
            acc_a, acc_s = self._slot(name)
            self._set_mask(name, other._masks.get(name))
            acc_a.merge(other._action[name])
            acc_s.merge(other._state[name])
            self._episodes[name] += other._episodes[name]

    @property
    def embodiments(self) -> tuple[str, ...]:
        return tuple(sorted(self._action))

    def _entry(
        self, a: RunningStatistics, s: RunningStatistics, episodes: int, mask: tuple[bool, ...]
    ) -> EmbodimentStatistics:
        action = dataclasses.replace(a.summary(), mask=mask)
        return EmbodimentStatistics(action, s.summary(), a.count, episodes)

    def _pooled_action(self, pooled: RunningStatistics) -> FeatureStatistics:
        """Pooled action statistics, dimension ``d`` over the embodiments that command ``d``."""
        names = self.embodiments
        full = pooled.summary()
        values = {k: list(getattr(full, k)) for k in _FIELDS}
        groups: dict[tuple[str, ...], list[int]] = {}
        for d in range(self.action_dim):
            members = tuple(n for n in names if self._masks[n][d]) or names
            groups.setdefault(members, []).append(d)
        for members, dims in groups.items():
            if members == names:
                continue
            part = RunningStatistics(self.action_dim, bins=self.bins)
            for n in members:
                part.merge(self._action[n])
            summary = part.summary()
            for d in dims:
                for k in _FIELDS:
                    values[k][d] = getattr(summary, k)[d]
        mask = tuple(any(self._masks[n][d] for n in names) for d in range(self.action_dim))
        return FeatureStatistics(
            **{k: tuple(v) for k, v in values.items()}, count=full.count, mask=mask
        )

    def result(self, metadata: Mapping[str, Any] | None = None) -> DatasetStatistics:
        if not self._action:
            raise DatasetError("statistics: no episodes were added")
        pooled_a = RunningStatistics(self.action_dim, bins=self.bins)
        pooled_s = RunningStatistics(self.state_dim, bins=self.bins)
        per: dict[str, EmbodimentStatistics] = {}
        for name in self.embodiments:
            pooled_a.merge(self._action[name])
            pooled_s.merge(self._state[name])
            per[name] = self._entry(
                self._action[name], self._state[name], self._episodes[name], self._masks[name]
            )
        pooled = EmbodimentStatistics(
            self._pooled_action(pooled_a),
            pooled_s.summary(),
            pooled_a.count,
            sum(self._episodes.values()),
        )
        return DatasetStatistics(per, pooled, dict(metadata or {}))


__all__ = [
    "DEFAULT_BINS",
    "POOLED",
    "DatasetStatistics",
    "EmbodimentStatistics",
    "FeatureStatistics",
    "RunningStatistics",
    "StatisticsAccumulator",
]
