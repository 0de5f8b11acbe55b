"""Masked action dimensions (``fetch``: rotation not commanded) in the dataset statistics."""

from __future__ import annotations

import json

import numpy as np
import pytest

from xembody.errors import ConfigError, DatasetError
from xembody.normalize import DatasetStatistics, StatisticsAccumulator

FETCH_MASK = (True, True, True, False, False, False, True)


def _episodes(rng: np.random.Generator, scale: float) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(rng.normal(0, scale, (40, 7)), rng.normal(0, 1, (40, 8))) for _ in range(3)]


def test_pooled_masked_dims_come_from_the_embodiments_that_command_them() -> None:
    rng = np.random.default_rng(0)
    panda, fetch = _episodes(rng, 0.2), _episodes(rng, 3.0)
    acc = StatisticsAccumulator()
    for a, s in panda:
        acc.add_episode("panda", a, s)
    for a, s in fetch:
        acc.add_episode("fetch", a, s, FETCH_MASK)
    stats = acc.result()
    A_panda = np.concatenate([a for a, _ in panda])
    A_all = np.concatenate([a for a, _ in panda + fetch])
    pooled = stats.pooled.action
    assert pooled.mask == (True,) * 7 and stats["fetch"].action.mask == FETCH_MASK
    assert stats["panda"].action.mask == (True,) * 7
    # rotation: panda's numbers only; translation and gripper: everyone's
    np.testing.assert_allclose(pooled.mean[3:6], A_panda.mean(0)[3:6], atol=1e-12)
    np.testing.assert_allclose(pooled.std[3:6], A_panda.std(0)[3:6], atol=1e-12)
    np.testing.assert_array_equal(pooled.max[3:6], A_panda.max(0)[3:6])
    np.testing.assert_allclose(
        np.array(pooled.mean)[[0, 1, 2, 6]], A_all.mean(0)[[0, 1, 2, 6]], atol=1e-12
    )
    assert pooled.count == len(A_all)
    # the per-embodiment entry keeps every dim (the numbers are what was stored)
    A_fetch = np.concatenate([a for a, _ in fetch])
    np.testing.assert_allclose(stats["fetch"].action.std, A_fetch.std(0), atol=1e-12)
    # JSON round trip keeps the mask
    back = DatasetStatistics.from_dict(json.loads(stats.to_json()))
    assert back["fetch"].action.mask == FETCH_MASK and back.pooled.state.mask is None


def test_a_dim_masked_everywhere_falls_back_to_all_data() -> None:
    rng = np.random.default_rng(1)
    acc = StatisticsAccumulator()
    for a, s in _episodes(rng, 1.0):
        acc.add_episode("fetch", a, s, FETCH_MASK)
    pooled = acc.result().pooled.action
    assert pooled.mask == FETCH_MASK
    assert pooled.std == acc.result()["fetch"].action.std


def test_mask_is_one_per_embodiment_and_survives_merge() -> None:
    rng = np.random.default_rng(2)
    (a, s), *_ = _episodes(rng, 1.0)
    acc = StatisticsAccumulator()
    acc.add_episode("fetch", a, s, FETCH_MASK)
    with pytest.raises(
        DatasetError, match=r"embodiment 'fetch' has mask .* \(one mask per embodiment\)"
    ):
        acc.add_episode("fetch", a, s)
    with pytest.raises(ConfigError, match=r"action_mask: expected 7 booleans, found 3"):
        acc.add_episode("panda", a, s, (True, True, True))
    other = StatisticsAccumulator()
    other.add_episode("fetch", a, s, FETCH_MASK)
    acc.merge(other)
    assert acc.result()["fetch"].action.mask == FETCH_MASK


def test_bad_mask_in_json_is_refused() -> None:
    rng = np.random.default_rng(3)
    acc = StatisticsAccumulator()
    for a, s in _episodes(rng, 1.0):
        acc.add_episode("fetch", a, s, FETCH_MASK)
    data = json.loads(acc.result().to_json())
    data["embodiments"]["fetch"]["action"]["mask"] = [True, False]
    with pytest.raises(DatasetError, match=r"embodiments.fetch.action.mask: expected one boolean"):
        DatasetStatistics.from_dict(data)


def test_episode_metadata_carries_the_registry_mask() -> None:
    from xembody.rlds.convert import convert_numeric, episode_example
    from xembody.rlds.synthetic import synthetic_episode
    from xembody.robots import get_robot

    config = get_robot("fetch")
    episode = synthetic_episode(config, steps=6, seed=0)
    numeric = convert_numeric(config, episode)
    example = episode_example(
        config, episode, numeric, image_size=(8, 8), joint_dim=7, pooled=False
    )
    np.testing.assert_array_equal(example["episode_metadata"]["action_mask"], FETCH_MASK)
