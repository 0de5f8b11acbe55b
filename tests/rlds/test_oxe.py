"""``xembody.rlds.oxe``: the OXE config entry, the standardize function and ``unscale_action``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from xembody.errors import ConfigError, DatasetError
from xembody.rlds.oxe import (
    ACTION_SCALE,
    OPENVLA_OXE_DATASET_CONFIG,
    OXE_DATASET_CONFIG,
    build_cameras,
    oxe_dataset_config,
    scale_from_metadata,
    standardize,
    unscale_action,
)


def test_unscale_inverts_the_stored_scaling() -> None:
    from xembody.normalize.scaling import ActionScaler

    rng = np.random.default_rng(0)
    raw = np.concatenate(
        [
            rng.uniform(-0.04, 0.04, (50, 3)),
            rng.uniform(-0.4, 0.4, (50, 3)),
            rng.uniform(0, 1, (50, 1)),
        ],
        axis=1,
    )
    stored = ActionScaler().scale(raw).scaled
    np.testing.assert_allclose(unscale_action(stored), raw, atol=1e-12)
    assert tuple(ActionScaler().bounds.tolist()) == ACTION_SCALE
    # a policy overshooting the stored range is clipped to it first (the gripper to [0, 1])
    out = unscale_action([[2.0, -3.0, 0.5, 1.5, 0, 0, 1.4]])
    np.testing.assert_allclose(out, [[0.05, -0.05, 0.025, 0.5, 0, 0, 1.0]])
    unclipped = unscale_action([[2.0, 0, 0, 0, 0, 0, -0.5]], clip=False)
    np.testing.assert_allclose(unclipped, [[0.1, 0, 0, 0, 0, 0, -0.5]])
    np.testing.assert_allclose(
        unscale_action(np.ones(7), scale=[1, 2, 3, 4, 5, 6, 7]), np.arange(1, 8)
    )


@pytest.mark.parametrize(
    ("action", "scale", "message"),
    [
        (np.zeros(6), None, r"action: expected shape \(\.\.\., 7\), found \(6,\)"),
        (np.full(7, np.nan), None, "action: NaN or inf"),
        (np.zeros(7), [1.0] * 6, "scale: expected 7 positive numbers"),
        (np.zeros(7), [0.05] * 6 + [0.0], "scale: expected 7 positive numbers"),
    ],
)
def test_unscale_rejects_bad_input(
    action: np.ndarray, scale: list[float] | None, message: str
) -> None:
    with pytest.raises(DatasetError if "NaN" in message else ConfigError, match=message):
        unscale_action(action, scale)


def test_scale_from_a_build_metadata() -> None:
    from xembody.normalize.scaling import ActionScaler

    assert scale_from_metadata({"action_bounds": ActionScaler().metadata()}) == ACTION_SCALE
    with pytest.raises(DatasetError, match=r"action_bounds\.scale"):
        scale_from_metadata({})
    with pytest.raises(DatasetError, match="has 2 numbers, expected 7"):
        scale_from_metadata({"action_bounds": {"scale": [1, 2]}})


def test_config_entry_follows_the_build_cameras(tmp_path: Path) -> None:
    assert OXE_DATASET_CONFIG["image_obs_keys"] == {
        "primary": "image", "secondary": None, "wrist": "wrist_image",
    }  # fmt: skip
    # exactly the keys each consumer's make_oxe_dataset_kwargs takes (it forwards any other one)
    assert sorted(OXE_DATASET_CONFIG) == [
        "action_encoding", "depth_obs_keys", "image_obs_keys", "proprio_encoding",
    ]  # fmt: skip
    assert sorted(OPENVLA_OXE_DATASET_CONFIG) == [
        "action_encoding", "depth_obs_keys", "image_obs_keys", "state_encoding", "state_obs_keys",
    ]  # fmt: skip
    assert (
        OXE_DATASET_CONFIG["action_encoding"] == 1 and OXE_DATASET_CONFIG["proprio_encoding"] == 2
    )
    assert oxe_dataset_config(("image",))["image_obs_keys"]["wrist"] is None
    none = oxe_dataset_config((), consumer="openvla")
    assert none["image_obs_keys"] == {"primary": None, "secondary": None, "wrist": None}
    none["state_obs_keys"].append("x")  # a copy: the module's entry is untouched
    assert OPENVLA_OXE_DATASET_CONFIG["state_obs_keys"] == ["state"]
    with pytest.raises(ConfigError, match="consumer: expected octo or openvla"):
        oxe_dataset_config((), consumer="lerobot")
    with pytest.raises(ConfigError, match="cameras: expected image and/or wrist_image"):
        oxe_dataset_config(("depth",))
    (tmp_path / "metadata.json").write_text(json.dumps({"cameras": ["image"]}))
    assert build_cameras(tmp_path) == ("image",)
    (tmp_path / "metadata.json").write_text(json.dumps({}))
    with pytest.raises(DatasetError, match="field 'cameras' missing"):
        build_cameras(tmp_path)
    with pytest.raises(DatasetError, match="cannot read the build's metadata"):
        build_cameras(tmp_path / "none")


def test_dataset_kwargs_need_a_build(tmp_path: Path) -> None:
    from xembody.rlds.oxe import octo_dataset_kwargs

    with pytest.raises(
        DatasetError, match=r"dataset_statistics.json: missing; build xdemo/all first"
    ):
        octo_dataset_kwargs("all", tmp_path)


def test_standardize_adds_float32_proprio() -> None:
    import tensorflow as tf

    traj = {
        "observation": {"state": tf.zeros((5, 8), tf.float32), "image": tf.fill([5], "png")},
        "action": tf.ones((5, 7), tf.float32),
        "language_instruction": tf.fill([5], "lift"),
    }
    out = standardize(traj)
    assert out["observation"]["proprio"].shape == (5, 8)
    assert out["observation"]["proprio"].dtype == tf.float32
    assert out["observation"]["image"] is traj["observation"]["image"]
    assert "proprio" not in traj["observation"]  # the input is not modified
