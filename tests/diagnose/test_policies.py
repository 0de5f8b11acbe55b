"""Policies trained over worker processes are bit for bit the ones trained in this process."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
import torch

from xembody.diagnose.data import Transitions, open_transitions, save_transitions
from xembody.diagnose.models import PolicySpec
from xembody.diagnose.policies import PolicyTask, run_policies
from xembody.diagnose.train import TrainConfig
from xembody.errors import ConfigError


def _data(n: int, seed: int, image: bool = False) -> Transitions:
    rng = np.random.default_rng(seed)
    return Transitions(
        rng.normal(size=(n, 6)).astype(np.float32),
        rng.uniform(-1, 1, (n, 7)).astype(np.float32),
        np.array(["a"] * n),
        np.arange(n) // 10,
        rng.integers(0, 256, (n, 2, 3, 16, 16), dtype=np.uint8) if image else None,
        np.ones((n, 7), dtype=bool),
    )


@pytest.mark.parametrize("image", [False, True])
def test_workers_train_the_same_weights_and_mse(image: bool) -> None:
    """Three policies (two seeds on one data set, one on another) with 1 and with 2 workers:
    every weight and every per-episode MSE equal, exactly."""
    sources = [functools.partial(_data, 80, k, image) for k in range(3)]  # 2: the test set
    spec = PolicySpec(obs_dim=6, hidden=16, image=image, image_size=16, cameras=2)

    def config(seed: int) -> TrainConfig:
        return TrainConfig(steps=6, batch_size=8, seed=seed, obs_noise=0.02)

    tasks = [
        PolicyTask(f"p{k}", data, spec, config(seed), {"a": 2})
        for k, (data, seed) in enumerate([(0, 0), (0, 1), (1, 0)])
    ]
    trained: list[int] = []
    serial = run_policies(sources, tasks, 1, keep_models=True, show_training=False)
    parallel = run_policies(
        sources, tasks, 2, keep_models=True, on_trained=lambda: trained.append(1)
    )
    assert len(trained) == 3
    for a, b in zip(serial, parallel, strict=True):
        sa, sb = a.model.state_dict(), b.model.state_dict()
        assert list(sa) == list(sb)
        assert all(torch.equal(sa[k], sb[k]) for k in sa)
        np.testing.assert_array_equal(a.episode_mse["a"], b.episode_mse["a"])
        assert a.rollouts == b.rollouts == {}
    weights = [torch.cat([p.flatten() for p in r.model.parameters()]) for r in serial]
    assert not torch.equal(weights[0], weights[1])  # the seed matters: the check is not vacuous
    assert not torch.equal(weights[0], weights[2])  # so does the data


def test_saved_transitions_round_trip(tmp_path: Path) -> None:
    data = _data(12, 0, image=True)
    back = open_transitions(save_transitions(data, tmp_path / "d"))
    for name in ("obs", "actions", "embodiment", "episode", "images", "mask"):
        np.testing.assert_array_equal(getattr(back, name), getattr(data, name))
    assert isinstance(back.images, np.memmap)  # read batch by batch, not loaded whole
    lowdim = open_transitions(save_transitions(_data(4, 1), tmp_path / "e"))
    assert lowdim.images is None


def test_workers_must_be_positive() -> None:
    with pytest.raises(ConfigError, match="workers"):
        run_policies([], [], 0)
