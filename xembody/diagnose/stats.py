"""Binomial intervals and the pooled-vs-single verdict."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from xembody.errors import ConfigError, DatasetError


@dataclass(frozen=True)
class Proportion:
    """``successes`` out of ``trials`` with its Wilson score interval (default 95%)."""

    successes: int
    trials: int
    low: float
    high: float

    @property
    def rate(self) -> float:
        return self.successes / self.trials if self.trials else float("nan")


def wilson_interval(successes: int, trials: int, z: float = 1.959963984540054) -> Proportion:
    """Wilson score interval for a binomial proportion (well behaved at 0 and 1)."""
    if trials < 0 or not 0 <= successes <= max(trials, 0):
        raise ConfigError(f"expected 0 <= successes <= trials, found {successes}/{trials}")
    if trials == 0:
        return Proportion(0, 0, 0.0, 1.0)
    p = successes / trials
    denom = 1 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    # the interval contains p; at 0 or trials successes rounding can put an end a hair past it
    low = min(max(0.0, centre - half), p)
    return Proportion(successes, trials, low, max(min(1.0, centre + half), p))


@dataclass(frozen=True)
class Verdict:
    """Whether pooling changed one robot's success, by a two-proportion test."""

    robot: str
    single: Proportion
    pooled: Proportion
    difference_points: float
    p_value: float
    label: str  # "pooling helps" | "pooling hurts" | "no significant difference"

    def sentence(self) -> str:
        sign = "+" if self.difference_points >= 0 else ""
        return (
            f"{self.robot}: {self.label}, by {sign}{self.difference_points:.0f} points "
            f"(single {100 * self.single.rate:.0f}%, pooled {100 * self.pooled.rate:.0f}%, "
            f"p={self.p_value:.3f})"
        )


def two_proportion_p_value(a: Proportion, b: Proportion) -> float:
    """Two-sided p-value of the pooled two-proportion z-test (1.0 when undefined)."""
    if a.trials == 0 or b.trials == 0:
        return 1.0
    pooled = (a.successes + b.successes) / (a.trials + b.trials)
    var = pooled * (1 - pooled) * (1 / a.trials + 1 / b.trials)
    if var <= 0:
        return 1.0
    zscore = (b.rate - a.rate) / math.sqrt(var)
    return math.erfc(abs(zscore) / math.sqrt(2))


def verdict(robot: str, single: Proportion, pooled: Proportion, alpha: float = 0.05) -> Verdict:
    diff = 100.0 * (pooled.rate - single.rate)
    p = two_proportion_p_value(single, pooled)
    if p < alpha:
        label = "pooling helps" if diff > 0 else "pooling hurts"
    else:
        label = "no significant difference"
    return Verdict(robot, single, pooled, diff, p, label)


@dataclass(frozen=True)
class OfflineVerdict:
    """Whether pooling changed one robot's held-out action MSE (paired over test episodes)."""

    robot: str
    single_mse: float
    pooled_mse: float
    ratio: float  # pooled / single
    p_value: float
    episodes: int
    label: str

    def sentence(self) -> str:
        return (
            f"{self.robot} (offline): {self.label}, MSE x{self.ratio:.2f} "
            f"(single {self.single_mse:.4f}, pooled {self.pooled_mse:.4f}, "
            f"{self.episodes} test episodes, p={self.p_value:.3f})"
        )


def offline_verdict(
    robot: str, single: list[float], pooled: list[float], alpha: float = 0.05
) -> OfflineVerdict:
    """Paired t-test of per-episode MSE (single vs pooled policy on the same test episodes)."""
    from scipy import stats

    a, b = np.asarray(single, dtype=np.float64), np.asarray(pooled, dtype=np.float64)
    if a.shape != b.shape or a.size == 0:
        raise DatasetError(
            f"expected two equal, non-empty per-episode lists, found {a.size}, {b.size}"
        )
    p = float(stats.ttest_rel(b, a).pvalue) if a.size > 1 and np.any(a != b) else 1.0
    p = 1.0 if not math.isfinite(p) else p
    ratio = float(b.mean() / a.mean()) if a.mean() > 0 else float("inf")
    if p < alpha:
        label = "pooling hurts" if b.mean() > a.mean() else "pooling helps"
    else:
        label = "no significant difference"
    return OfflineVerdict(robot, float(a.mean()), float(b.mean()), ratio, p, int(a.size), label)


__all__ = [
    "OfflineVerdict",
    "Proportion",
    "Verdict",
    "offline_verdict",
    "two_proportion_p_value",
    "verdict",
    "wilson_interval",
]
