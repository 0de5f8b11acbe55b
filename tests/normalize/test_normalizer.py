"""Normalizer: masked mean/std and bounds normalization, numpy and torch."""

from __future__ import annotations

import numpy as np
import pytest

from xembody.errors import ConfigError
from xembody.normalize import Normalizer, StatisticsAccumulator


@pytest.fixture(scope="module")
def stats():  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(1)
    acc = StatisticsAccumulator()
    a = np.clip(rng.normal(0.1, 0.3, size=(500, 7)), -1, 1)
    a[:, 6] = rng.uniform(0, 1, 500)
    s = rng.normal(0.2, 0.05, size=(501, 8))
    acc.add_episode("panda", a, s)
    return acc.result(), a, s


def test_mean_std_masks_the_gripper(stats) -> None:  # type: ignore[no-untyped-def]
    result, a, _ = stats
    norm = Normalizer.from_statistics(result, "panda", "action")
    y = norm.normalize(a)
    np.testing.assert_allclose(y[:, :6].mean(0), 0.0, atol=1e-12)
    np.testing.assert_allclose(y[:, :6].std(0), 1.0, atol=1e-12)
    np.testing.assert_array_equal(y[:, 6], a[:, 6])  # gripper untouched
    np.testing.assert_allclose(norm.unnormalize(y), a, atol=1e-12)


def test_bounds_mode_and_state(stats) -> None:  # type: ignore[no-untyped-def]
    result, _, s = stats
    norm = Normalizer.from_statistics(result, "all", "state", mode="bounds", mask=[True] * 8)
    y = norm.normalize(s)
    np.testing.assert_allclose(np.quantile(y, 0.01, axis=0), -1.0, atol=1e-2)
    np.testing.assert_allclose(np.quantile(y, 0.99, axis=0), 1.0, atol=1e-2)
    np.testing.assert_allclose(norm.unnormalize(y), s, atol=1e-12)
    assert y.dtype == np.float64
    assert norm.normalize(s.astype(np.float32)).dtype == np.float32


def test_torch_tensors_round_trip(stats) -> None:  # type: ignore[no-untyped-def]
    import torch

    result, a, _ = stats
    norm = Normalizer.from_statistics(result, feature="action")
    x = torch.tensor(a, dtype=torch.float32).reshape(25, 20, 7)
    y = norm.normalize(x)
    assert isinstance(y, torch.Tensor) and y.dtype == torch.float32 and y.shape == x.shape
    np.testing.assert_allclose(y.numpy(), norm.normalize(a.reshape(25, 20, 7)), atol=1e-5)
    torch.testing.assert_close(norm.unnormalize(y), x, atol=1e-5, rtol=1e-5)


def test_constant_dimension_is_not_blown_up() -> None:
    norm = Normalizer(np.array([1.0, 2.0]), np.array([0.0, 2.0]), np.array([True, True]))
    np.testing.assert_allclose(norm.normalize(np.array([[1.5, 4.0]])), [[0.5, 1.0]])


def test_normalizer_errors(stats) -> None:  # type: ignore[no-untyped-def]
    result, _, _ = stats
    with pytest.raises(
        ConfigError,
        match=r"feature: expected one of \['action', 'state'\], found 'actions' \(did you mean 'action'\?\)",
    ):
        Normalizer.from_statistics(result, feature="actions")
    with pytest.raises(
        ConfigError, match=r"mode: expected one of \['mean_std', 'bounds'\], found 'minmax'"
    ):
        Normalizer.from_statistics(result, mode="minmax")
    with pytest.raises(ConfigError, match=r"mask: expected 7 booleans, found shape \(8,\)"):
        Normalizer.from_statistics(result, mask=[True] * 8)
    with pytest.raises(ConfigError, match=r"x: expected shape \(\.\.\., 7\), found \(3, 8\)"):
        Normalizer.from_statistics(result).normalize(np.zeros((3, 8)))
