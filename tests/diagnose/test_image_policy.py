"""The CPU-sized image policy: crops, shared encoder, no object poses, and the image pipeline
(train, offline MSE, a short closed-loop rollout from pixels)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from xembody.diagnose.data import Transitions
from xembody.diagnose.models import ENCODERS, ConvEncoder, PolicySpec, make_policy, random_crops
from xembody.diagnose.train import TrainConfig, train_bc
from xembody.errors import ConfigError


def test_random_crops_are_windows_of_each_image() -> None:
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, (4, 2, 3, 12, 12), dtype=np.uint8)
    crops = random_crops(images, 4, np.random.default_rng(1))
    assert crops.shape == (4, 2, 3, 8, 8)
    offsets = np.random.default_rng(1).integers(0, 5, size=(4, 2, 2))
    for i in range(4):
        for k in range(2):
            y, x = offsets[i, k]
            np.testing.assert_array_equal(crops[i, k], images[i, k, :, y : y + 8, x : x + 8])
    assert len({tuple(o) for o in offsets.reshape(-1, 2)}) > 1  # not one window for all


def test_evaluation_sees_the_centre_crop() -> None:
    torch.manual_seed(0)
    spec = PolicySpec(obs_dim=4, image=True, image_size=16, cameras=2, crop=4)
    model = make_policy(spec).eval()
    images = torch.randint(0, 256, (3, 2, 3, 16, 16), dtype=torch.uint8)
    obs = torch.randn(3, 4)
    with torch.no_grad():
        full = model(obs, images)
        centre = model(obs, images[..., 2:14, 2:14])
    assert torch.equal(full, centre)
    assert isinstance(model.encoder, ConvEncoder) and model.encoder.out_dim == 64


def test_spec_checks_encoder_and_crop() -> None:
    with pytest.raises(ConfigError, match="encoder"):
        PolicySpec(obs_dim=4, encoder="vit")
    with pytest.raises(ConfigError, match="crop"):
        PolicySpec(obs_dim=4, image=True, image_size=8, crop=8)


def test_cli_encoder_choices_are_the_models() -> None:
    from xembody.cli import build_parser

    action = next(
        a
        for a in build_parser()._subparsers._group_actions[0].choices["diagnose"]._actions  # type: ignore[union-attr]
        if "--encoder" in a.option_strings
    )
    assert tuple(action.choices) == ("auto", *ENCODERS)


def test_image_policy_trains_and_rolls_out_from_pixels() -> None:
    """Train a crop-augmented image policy on random pixels for a few steps (same seed, same
    weights), then roll it out closed loop for a few steps in a camera env; the policy's vector
    input has no object pose (10 arm features + the gripper rate)."""
    from xembody.diagnose.evaluate import RolloutJob, RolloutPool

    rng = np.random.default_rng(0)
    n = 40
    data = Transitions(
        rng.normal(size=(n, 11)).astype(np.float32), rng.uniform(-1, 1, (n, 7)).astype(np.float32),
        np.array(["panda"] * n), np.arange(n) // 10,
        rng.integers(0, 256, (n, 2, 3, 16, 16), dtype=np.uint8), np.ones((n, 7), dtype=bool),
    )  # fmt: skip
    spec = PolicySpec(obs_dim=11, history=2, history_inputs="gripper", image=True, image_size=16,
                      cameras=2, crop=4, objects=False)  # fmt: skip
    config = TrainConfig(steps=3, batch_size=8, seed=0)
    a, b = train_bc(data, spec, config), train_bc(data, spec, config)
    assert all(torch.equal(x, y) for x, y in zip(a.parameters(), b.parameters(), strict=True))
    job = RolloutJob("Lift", "panda", rollouts=1, image_size=16, horizon=4)
    with RolloutPool(1) as pool:
        ((phases,),) = pool.run(a, [job], image=True)
    assert phases.steps == 4
