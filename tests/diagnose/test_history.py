"""``--history``: the policy sees earlier frames the same way in training and in closed loop."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from xembody.diagnose.data import EpisodeArrays, transitions_from_episodes
from xembody.diagnose.evaluate import policy_fn
from xembody.diagnose.models import PolicySpec, make_policy, policy_features, with_history
from xembody.errors import ConfigError


def _episode(T: int = 6, seed: int = 0) -> EpisodeArrays:
    rng = np.random.default_rng(seed)
    state = np.concatenate(
        [rng.normal(size=(T, 3)), np.tile([1.0, 0, 0, 0], (T, 1)), rng.uniform(0, 0.08, (T, 1))],
        axis=1,
    )
    objects = np.concatenate([rng.normal(size=(T, 3)), np.tile([0, 0, 0, 1.0], (T, 1))], axis=1)
    return EpisodeArrays(
        "panda", "panda/Lift/session_0/episode_0", True, state, objects,
        rng.normal(size=(T, 7)).astype(np.float32), np.ones(7, bool),
    )  # fmt: skip


def test_with_history_appends_the_change_since_earlier_frames() -> None:
    x = np.arange(12, dtype=float).reshape(4, 3) ** 2
    h = with_history(x, 2)
    assert h.shape == (4, 6)
    np.testing.assert_array_equal(h[:, :3], x)
    np.testing.assert_array_equal(h[0, 3:], 0.0)  # before the first frame: the first frame
    np.testing.assert_array_equal(h[2, 3:], x[2] - x[1])
    assert with_history(x, 1) is x
    y = np.arange(44, dtype=float).reshape(4, 11) ** 2
    g = with_history(y, 3, "gripper")  # only the width column (9) is differenced
    assert g.shape == (4, 13)
    np.testing.assert_array_equal(g[3, 11:], [y[3, 9] - y[2, 9], y[3, 9] - y[1, 9]])
    with pytest.raises(ConfigError, match="history"):
        with_history(x, 0)


def test_rollout_features_equal_training_features_step_by_step() -> None:
    """policy_fn rebuilds, from one observation at a time, the rows transitions_from_episodes
    trained on (and starts over at reset)."""
    ep = _episode()
    data = transitions_from_episodes([ep], history=3, history_inputs="gripper")
    model = make_policy(PolicySpec(obs_dim=data.obs.shape[1], history=3, history_inputs="gripper"))
    seen: list[np.ndarray] = []
    model.forward = lambda x, imgs=None: (seen.append(x.numpy()[0]), torch.zeros(1, 7))[1]  # type: ignore[method-assign]
    act = policy_fn(model)
    for _ in range(2):
        act.reset()  # type: ignore[attr-defined]
        seen.clear()
        for t in range(len(ep)):
            act({"state": ep.state[t].astype(np.float32), "object_state": ep.object_state[t]})
        np.testing.assert_allclose(np.stack(seen), data.obs, atol=1e-5)
    memoryless = transitions_from_episodes([ep])
    np.testing.assert_allclose(memoryless.obs, policy_features(ep.state, ep.object_state))
