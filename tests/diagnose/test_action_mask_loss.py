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


def test_an_output_no_training_episode_commands_is_commanded_as_zero() -> None:
    """A policy trained only on episodes that mask a dimension (SO-101's droll) has not learnt
    it: its rollouts command zero motion there, and every other output is the network's."""
    from xembody.diagnose.evaluate import clip_action, policy_fn
    from xembody.diagnose.models import policy_features

    rng = np.random.default_rng(1)
    n = 64
    obs_dim = policy_features(np.zeros((1, 8)), np.zeros((1, 7))).shape[1]
    obs = rng.normal(size=(n, obs_dim)).astype(np.float32)
    actions = rng.uniform(-1, 1, (n, 7)).astype(np.float32)
    mask = np.ones((n, 7), dtype=bool)
    mask[:, 3] = False
    data = Transitions(obs, actions, np.array(["so101"] * n), np.arange(n) // 8, None, mask)
    spec = PolicySpec(obs_dim=obs_dim)
    model = train_bc(data, spec, TrainConfig(steps=5, batch_size=16))
    assert model.learnt.tolist() == [1.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0]
    o = {"state": rng.normal(size=8).astype(np.float32), "object_state": np.zeros(7, np.float32)}
    raw = model(torch.from_numpy(policy_features(o["state"][None], o["object_state"][None])))[0]
    a = policy_fn(model)(o)
    assert a[3] == 0.0 and raw[3] != 0.0
    others = [0, 1, 2, 4, 5, 6]
    expected = clip_action(raw.detach().numpy().astype(np.float64))
    np.testing.assert_allclose(a[others], expected[others], rtol=1e-6)
    unmasked = Transitions(obs, actions, data.embodiment, data.episode)
    full = train_bc(unmasked, spec, TrainConfig(steps=5, batch_size=16))
    assert bool(full.learnt.all())
