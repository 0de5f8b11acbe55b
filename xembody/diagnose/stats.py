"""Binomial intervals and the pooled-vs-single verdict.

With one training seed a verdict's p-value is the two-proportion z-test over the rollouts. With
several, the seeds are the unit: :func:`seed_bootstrap_p_value` resamples the training seeds,
then each seed's rollouts (a hierarchical bootstrap), so a difference that one seed alone makes
is not counted as many independent rollouts; the verdict's label follows that p-value.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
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


#: resamples of :func:`seed_bootstrap_p_value` (p-values resolve to about 1e-4)
BOOTSTRAP_RESAMPLES = 10_000


@dataclass(frozen=True)
class Verdict:
    """Whether pooling changed one robot's success: by a two-proportion test over the rollouts,
    and with several training seeds by a seed-level bootstrap (:func:`seed_bootstrap_p_value`),
    which then decides the label."""

    robot: str
    single: Proportion
    pooled: Proportion
    difference_points: float
    p_value: float  # two-proportion z-test, every rollout counted as independent
    label: str  # "pooling helps" | "pooling hurts" | "no significant difference"
    seeds: int = 1  # training seeds per policy
    #: with ``seeds > 1``: the hierarchical bootstrap's p-value (seeds, then their rollouts)
    seed_p_value: float | None = None

    def sentence(self) -> str:
        sign = "+" if self.difference_points >= 0 else ""
        if self.seed_p_value is None:
            test = f"p={self.p_value:.3f}"
        else:
            test = (
                f"p={self.seed_p_value:.3f} over {self.seeds} training seeds (bootstrap of "
                f"seeds, then rollouts); p={self.p_value:.3f} over rollouts"
            )
        return (
            f"{self.robot}: {self.label}, by {sign}{self.difference_points:.0f} points "
            f"(single {100 * self.single.rate:.0f}%, pooled {100 * self.pooled.rate:.0f}%, "
            f"{test})"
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


def seed_bootstrap_p_value(
    a: Sequence[tuple[int, int]],
    b: Sequence[tuple[int, int]],
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = 0,
) -> float:
    """Two-sided p-value that arms ``a`` and ``b`` succeed equally often, seeds as the unit.

    Each arm is ``(successes, rollouts)`` per training seed. The statistic is the difference of
    the arms' mean per-seed rates; each resample draws an arm's seeds with replacement, then each
    drawn seed's rollouts with replacement (a binomial draw at its rate), for both sources of
    variance: which seeds were trained and which episodes were rolled out. The p-value is the
    share of resampled differences at least as far from the observed one as it is from zero,
    ``(1 + count) / (1 + resamples)``; deterministic for a given ``seed``.
    """
    if not a or not b:
        raise ConfigError("seed bootstrap: expected at least one seed per arm, found none")
    for successes, trials in (*a, *b):
        if trials < 1 or not 0 <= successes <= trials:
            raise ConfigError(
                f"seed bootstrap: expected 0 <= successes <= rollouts >= 1 per seed, found "
                f"{successes}/{trials}"
            )
    rng = np.random.default_rng(seed)

    def resampled(arm: Sequence[tuple[int, int]]) -> tuple[float, np.ndarray]:
        rates = np.array([s / n for s, n in arm])
        trials = np.array([n for _, n in arm])
        pick = rng.integers(0, len(arm), size=(resamples, len(arm)))
        return float(rates.mean()), (rng.binomial(trials[pick], rates[pick]) / trials[pick]).mean(1)

    mean_a, boot_a = resampled(a)
    mean_b, boot_b = resampled(b)
    observed = mean_b - mean_a
    if observed == 0.0:
        return 1.0
    spread = np.abs((boot_b - boot_a) - observed)
    return float((1 + np.count_nonzero(spread >= abs(observed))) / (1 + resamples))


def verdict(
    robot: str,
    single: Proportion,
    pooled: Proportion,
    alpha: float = 0.05,
    *,
    seed_counts: tuple[Sequence[tuple[int, int]], Sequence[tuple[int, int]]] | None = None,
) -> Verdict:
    """Single vs pooled on ``robot``. ``seed_counts``: ``(single, pooled)`` per-seed
    ``(successes, rollouts)``; with more than one seed the label follows the seed-level test."""
    diff = 100.0 * (pooled.rate - single.rate)
    p = two_proportion_p_value(single, pooled)
    seeds, seed_p = 1, None
    if seed_counts is not None and max(len(seed_counts[0]), len(seed_counts[1])) > 1:
        seeds = max(len(seed_counts[0]), len(seed_counts[1]))
        seed_p = seed_bootstrap_p_value(*seed_counts)
    decisive = p if seed_p is None else seed_p
    if decisive < alpha:
        label = "pooling helps" if diff > 0 else "pooling hurts"
    else:
        label = "no significant difference"
    return Verdict(robot, single, pooled, diff, p, label, seeds, seed_p)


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
    "BOOTSTRAP_RESAMPLES",
    "OfflineVerdict",
    "Proportion",
    "Verdict",
    "offline_verdict",
    "seed_bootstrap_p_value",
    "two_proportion_p_value",
    "verdict",
    "wilson_interval",
]
