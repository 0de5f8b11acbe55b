"""Wilson intervals, the two-proportion test and verdict labels."""

from __future__ import annotations

import math

import pytest

from xembody.diagnose.stats import two_proportion_p_value, verdict, wilson_interval
from xembody.errors import ConfigError


def test_wilson_known_value() -> None:
    # 8/10 at 95%: the textbook Wilson interval is [0.490, 0.943].
    p = wilson_interval(8, 10)
    assert p.rate == pytest.approx(0.8)
    assert p.low == pytest.approx(0.4902, abs=1e-3)
    assert p.high == pytest.approx(0.9433, abs=1e-3)


def test_wilson_edges_stay_in_unit_interval() -> None:
    zero, full = wilson_interval(0, 20), wilson_interval(20, 20)
    assert zero.low == 0.0 and 0.1 < zero.high < 0.2
    assert full.high == 1.0 and 0.8 < full.low < 0.9


def test_wilson_interval_always_contains_the_rate() -> None:
    """At 0 successes rounding left the low end a hair above 0 for some trial counts (3, 6, 7,
    12, 14, ...), which made the plot's error bar negative and the Stack diagnostic crash."""
    for n in range(1, 300):
        for k in (0, n):
            p = wilson_interval(k, n)
            assert p.low <= p.rate <= p.high, (k, n)


def test_wilson_rejects_impossible_counts() -> None:
    with pytest.raises(ConfigError, match="0 <= successes <= trials"):
        wilson_interval(5, 3)


def test_p_value_symmetric_and_significant() -> None:
    a, b = wilson_interval(18, 20), wilson_interval(6, 20)
    assert two_proportion_p_value(a, b) == pytest.approx(two_proportion_p_value(b, a))
    assert two_proportion_p_value(a, b) < 0.001
    assert math.isclose(two_proportion_p_value(a, a), 1.0)


def test_verdict_labels() -> None:
    single = wilson_interval(18, 20)
    assert verdict("ur5e", single, wilson_interval(6, 20)).label == "pooling hurts"
    assert verdict("ur5e", wilson_interval(6, 20), single).label == "pooling helps"
    same = verdict("ur5e", single, wilson_interval(17, 20))
    assert same.label == "no significant difference"
    assert "by -5 points" in same.sentence()


def test_seed_bootstrap_treats_seeds_as_the_unit() -> None:
    """A drop that one training seed of three makes alone: significant counted over rollouts,
    not over seeds; the same drop in every seed is significant both ways."""
    from xembody.diagnose.stats import seed_bootstrap_p_value

    single = [(20, 20), (20, 20), (19, 20)]
    one_bad_seed = [(20, 20), (20, 20), (5, 20)]
    every_seed = [(12, 20), (11, 20), (13, 20)]
    assert two_proportion_p_value(wilson_interval(59, 60), wilson_interval(45, 60)) < 0.001
    assert seed_bootstrap_p_value(single, one_bad_seed) > 0.05
    assert seed_bootstrap_p_value(single, every_seed) < 0.01
    assert seed_bootstrap_p_value(single, single) == 1.0
    again = seed_bootstrap_p_value(single, one_bad_seed)
    assert seed_bootstrap_p_value(single, one_bad_seed) == again  # deterministic
    with pytest.raises(ConfigError, match="successes <= rollouts"):
        seed_bootstrap_p_value([(3, 2)], single)


def test_with_seeds_the_verdict_follows_the_seed_level_test() -> None:
    single, pooled = wilson_interval(59, 60), wilson_interval(45, 60)
    counts = ([(20, 20), (20, 20), (19, 20)], [(20, 20), (20, 20), (5, 20)])
    assert verdict("panda", single, pooled).label == "pooling hurts"  # one seed: rollouts
    v = verdict("panda", single, pooled, seed_counts=counts)
    assert v.label == "no significant difference" and v.seeds == 3
    assert v.p_value < 0.001 < 0.05 < (v.seed_p_value or 0.0)
    assert "over 3 training seeds" in v.sentence() and "over rollouts" in v.sentence()
    one = verdict("panda", single, pooled, seed_counts=([(59, 60)], [(45, 60)]))
    assert one.seed_p_value is None and one.label == "pooling hurts"
