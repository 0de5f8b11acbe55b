"""The BC loss ignores action dimensions an embodiment does not command (per-sample mask)."""

from __future__ import annotations

import numpy as np
import torch

from xembody.diagnose.data import Transitions
from xembody.diagnose.models import PolicySpec
from xembody.diagnose.train import TrainConfig, train_bc


def _weights(model: torch.nn.Module) -> torch.Tensor:
    return torch.cat([p.detach().flatten() for p in model.parameters()])


def test_masked_targets_do_not_change_training() -> None:
    rng = np.random.default_rng(0)
    n = 64
    obs = rng.normal(size=(n, 10)).astype(np.float32)
    actions = rng.uniform(-1, 1, (n, 7)).astype(np.float32)
    embodiment = np.array(["panda"] * (n // 2) + ["fetch"] * (n // 2))
    episode = np.arange(n) // 8
    mask = np.ones((n, 7), dtype=bool)
    mask[n // 2 :, 3:6] = False  # fetch: rotation not commanded
    garbage = actions.copy()
    garbage[n // 2 :, 3:6] = 100.0
    spec, config = PolicySpec(obs_dim=10), TrainConfig(steps=5, batch_size=16)
    clean = train_bc(Transitions(obs, actions, embodiment, episode, None, mask), spec, config)
    dirty = train_bc(Transitions(obs, garbage, embodiment, episode, None, mask), spec, config)
    assert torch.equal(_weights(clean), _weights(dirty))
    unmasked = train_bc(Transitions(obs, garbage, embodiment, episode, None, None), spec, config)
    assert not torch.equal(_weights(clean), _weights(unmasked))
    fetch = Transitions(obs, actions, embodiment, episode, None, mask).select("fetch")
    assert fetch.mask is not None and not fetch.mask[:, 3:6].any()
