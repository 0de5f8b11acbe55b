"""Dataset statistics: per-embodiment and pooled action and state statistics, and their file.

The streaming estimator is :class:`~xembody.normalize.running.RunningStatistics`
(:mod:`xembody.normalize.running`, re-exported here): exact moments, min and max, and quantiles
within a stated bound, mergeable across workers.

:class:`StatisticsAccumulator` keeps one action and one state summary per embodiment; pooled
statistics are the exact merge of all of them. :class:`DatasetStatistics` is the finished,
JSON-serializable result (``xembody_statistics.json``, docs/conventions.md).
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from xembody.errors import ConfigError, DatasetError, RecordingError
from xembody.normalize._checks import float_array
from xembody.normalize.running import DEFAULT_BINS, RunningStatistics

SCHEMA = 1
_FIELDS = ("mean", "std", "min", "max", "q01", "q99", "quantile_error_bound")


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


def summarize(running: RunningStatistics) -> FeatureStatistics:
    """The finished per-dimension statistics of ``running`` (mean, std, min, max, q01, q99, bound)."""
    q01, q99 = running.quantile([0.01, 0.99])
    return FeatureStatistics(
        mean=tuple(running.mean.tolist()),
        std=tuple(running.std.tolist()),
        min=tuple(running.min.tolist()),
        max=tuple(running.max.tolist()),
        q01=tuple(q01.tolist()),
        q99=tuple(q99.tolist()),
        quantile_error_bound=tuple(running.quantile_error_bound().tolist()),
        count=running.count,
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
        from xembody._atomic import atomic_write_text

        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(target, self.to_json() + "\n")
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
            raise ConfigError(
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
            raise ConfigError(
                f"action_mask: expected {self.action_dim} booleans, found {len(mask)} "
                f"for {embodiment!r}"
            )
        known = self._masks.setdefault(embodiment, mask)
        if known != mask:
            raise DatasetError(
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
            raise ConfigError(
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
        action = dataclasses.replace(summarize(a), mask=mask)
        return EmbodimentStatistics(action, summarize(s), a.count, episodes)

    def _pooled_action(self, pooled: RunningStatistics) -> FeatureStatistics:
        """Pooled action statistics, dimension ``d`` over the embodiments that command ``d``."""
        names = self.embodiments
        full = summarize(pooled)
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
            summary = summarize(part)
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
            summarize(pooled_s),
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
    "summarize",
]
