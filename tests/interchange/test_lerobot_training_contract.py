"""The four kinds of LeRobot export that ``lerobot-train`` was run on (per robot and pooled, with
and without cameras) hold what lerobot 0.4.4's training reads, checked without lerobot.

What lerobot reads, from its source (``lerobot/datasets/utils.py`` ``dataset_to_policy_features``,
``check_delta_timestamps``; ``lerobot/configs/policies.py``; ACT's and Diffusion's
``validate_features``; ``lerobot/processor/normalize_processor.py``):

- ``image``/``video`` features are VISUAL inputs (3-D shape, ``names[2] == "channels"`` for HWC);
  ``observation.environment_state`` is the ENV input; every other ``observation.*`` key is a STATE
  input and is normalized, so none may be bool; ``action`` is the ACTION output. ACT and
  Diffusion refuse a dataset with neither a VISUAL nor an ENV input.
- every normalized feature takes mean/std (and min/max) of its shape from ``meta/stats.json``.
- ``timestamp`` must sit on the ``1 / fps`` grid within ``tolerance_s`` (1e-4 s) for
  ``delta_timestamps``; ``action_is_pad`` comes from ``dataset_from_index``/``dataset_to_index``.
- ``--dataset.episodes`` selects episodes by ``episode_index`` (the train split of
  ``meta/xembody.json``).
- every frame's ``action`` is a training target (lerobot masks only ``action_is_pad``, the chunk
  steps past ``dataset_to_index``; it cannot mask by a dataset column): every one is an executed
  motion (xdemo 3.0.0, export format 3).

The exports come from HDF5 recordings of the built-in panda and ur5e (``ingest`` -> ``build`` ->
``export``), so no simulator runs here.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from xembody.interchange import lerobot_format as lr

ROBOTS = ("panda", "ur5e")
SESSIONS, IMAGE, RATE = 3, 16, 20.0
#: lerobot's default ``TrainPipelineConfig.tolerance_s``.
TOLERANCE_S = 1e-4
POLICY_INPUT_TYPES = ("float32", "float64", "image", "video")


def _recording(path: Path, config: Any, session: int, cameras: bool) -> None:
    lim = np.asarray(config.joint_limits)
    mid, half = lim.mean(axis=1), (lim[:, 1] - lim[:, 0]) / 8
    with h5py.File(path, "w") as f:
        for k in range(2):
            rng = np.random.default_rng([session, k, config.dof])
            t = np.arange(24 + 3 * k) / RATE
            g = f.create_group(f"episode_{k}")
            freq = rng.uniform(0.2, 0.5, config.dof)
            g["joint_positions"] = mid + half * np.sin(2 * np.pi * freq * t[:, None])
            g["joint_names"] = np.array(config.joint_names, dtype=h5py.string_dtype())
            g["timestamps"] = t
            g["gripper_width"] = np.where(t < t[-1] / 2, 0.08, 0.02)
            cube = np.tile([0.1, 0.0, 0.82, 0.0, 0.0, 0.0, 1.0], (t.size, 1))
            cube[:, 2] += 0.01 * t
            g["object_state"] = cube
            g["reward"] = (np.arange(t.size) == t.size - 1).astype(float)
            if cameras:
                size = (t.size, IMAGE, IMAGE, 3)
                g["images/agentview"] = rng.integers(0, 255, size, dtype=np.uint8)
                g["images/robot0_eye_in_hand"] = rng.integers(0, 255, size, dtype=np.uint8)


@pytest.fixture(scope="module")
def exports(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    import tensorflow_datasets as tfds

    from xembody.interchange.ingest import ingest
    from xembody.interchange.lerobot_export import export_lerobot
    from xembody.rlds.build import build
    from xembody.robots.registry import load_registry

    tfds.disable_progress_bar()
    registry = load_registry()
    work = tmp_path_factory.mktemp("lerobot_training")
    out: dict[str, Path] = {}
    for kind, cameras in (("img", True), ("lowdim", False)):
        raw, data = work / f"raw_{kind}", work / f"tfds_{kind}"
        for robot in ROBOTS:
            for s in range(SESSIONS):
                source = work / f"{kind}_{robot}_{s}.h5"
                _recording(source, registry[robot], s, cameras)
                ingest(robot, "hdf5", source, raw, task="Lift", session=s)
        build(raw, data_dir=data, configs=["panda", "all"], image_size=IMAGE if cameras else None)
        for config in ("panda", "all"):
            out[f"{kind}_{config}"] = export_lerobot(
                f"xdemo/{config}", work / f"{kind}_{config}", data_dir=data, split="all"
            ).root
    return out


def _read(root: Path) -> tuple[dict[str, Any], dict[str, Any], Any, list[dict[str, Any]]]:
    import pyarrow.parquet as pq

    info = json.loads((root / lr.INFO_PATH).read_text())
    stats = json.loads((root / lr.STATS_PATH).read_text())
    data = lr.read_parquet_dir(root, "data")
    episodes = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    return info, stats, data, episodes


@pytest.mark.parametrize("name", ["img_panda", "img_all", "lowdim_panda", "lowdim_all"])
def test_export_holds_what_lerobot_train_reads(exports: dict[str, Path], name: str) -> None:
    info, stats, data, episodes = _read(exports[name])
    features = info["features"]
    visual = [k for k, f in features.items() if f["dtype"] in ("image", "video")]
    assert bool(visual) == name.startswith("img")
    assert visual == [] or visual == ["observation.images.image", "observation.images.wrist_image"]
    for key in visual:
        assert len(features[key]["shape"]) == 3 and features[key]["names"][2] == "channels"
    # ACT / Diffusion need a VISUAL or an ENV input: the camera-less exports have object poses
    assert features["observation.environment_state"]["dtype"] == "float32"
    assert features["observation.state"]["shape"] == [8]
    assert features["action"] == {
        "dtype": "float32", "shape": [7],
        "names": ["dx", "dy", "dz", "droll", "dpitch", "dyaw", "gripper"],
    }  # fmt: skip
    # every observation.* key is a normalized policy input: numbers or images, never bool
    inputs = [k for k in features if k.startswith("observation.")]
    assert {features[k]["dtype"] for k in inputs} <= set(POLICY_INPUT_TYPES)
    assert [k for k in features if k.startswith("action")] == ["action"]
    for key in [*inputs, "action"]:
        shape = (3, 1, 1) if key in visual else tuple(features[key]["shape"])
        for stat in ("mean", "std", "min", "max", "q01", "q99"):
            value = np.asarray(stats[key][stat], dtype=np.float64)
            assert value.shape == shape and np.isfinite(value).all(), (key, stat)
    if name.endswith("_all"):
        assert "joint_state_mask" in features and "joint_state_mask" not in stats
    # delta_timestamps: frames on the 1/fps grid (lerobot's tolerance), episodes back to back
    fps = info["fps"]
    timestamp = lr.column_array(data, "timestamp").astype(np.float64)
    frame_index = lr.column_array(data, "frame_index")
    assert np.abs(timestamp - frame_index / fps).max() < TOLERANCE_S
    starts = [e["dataset_from_index"] for e in episodes]
    ends = [e["dataset_to_index"] for e in episodes]
    assert starts == [0, *ends[:-1]] and ends[-1] == info["total_frames"] == data.num_rows
    episode_index = lr.column_array(data, "episode_index")
    for e in episodes:
        rows = episode_index[e["dataset_from_index"] : e["dataset_to_index"]]
        assert np.all(rows == e["episode_index"]) and rows.size == e["length"]
    # the train split as --dataset.episodes: episodes of the train sessions, first in order
    splits = json.loads((exports[name] / lr.XEMBODY_META_PATH).read_text())["splits"]
    assert splits["train"] == list(range(len(splits["train"]))) and splits["train"]
    assert {episodes[i]["xembody/split"] for i in splits["train"]} == {"train"}
    # one frame per action: no target is the terminal step's zero-motion placeholder
    action = lr.column_array(data, "action")
    assert not np.all(action[:, :6] == 0.0, axis=1).any()
    assert "is_action_pad" not in features
    assert sorted({e["length"] for e in episodes}) == [23, 26]  # recordings of 24 and 27 steps
    done = lr.column_array(data, "next.done")
    np.testing.assert_array_equal(np.flatnonzero(done), np.asarray(ends) - 1)
    reward = lr.column_array(data, "next.reward")  # the recordings' final reward of 1
    np.testing.assert_array_equal(reward, done.astype(np.float32))
    assert stats["action"]["count"] == [info["total_frames"]]


@pytest.mark.parametrize("name", ["img_panda", "lowdim_all"])
def test_frames_are_the_xdemo_steps_that_have_an_action(
    exports: dict[str, Path], name: str
) -> None:
    """Frame ``t`` holds xdemo step ``t`` (its observation and the action executed from it), for
    every step; the pose the last action reached is in the episodes table."""
    import tensorflow_datasets as tfds

    from xembody.rlds.locate import locate

    root = exports[name]
    kind, config = name.split("_")
    builder = tfds.builder_from_directory(
        str(locate(f"xdemo/{config}", root.parent / f"tfds_{kind}").path)
    )
    _, _, data, episodes = _read(root)
    assert not (root / lr.TERMINAL_PATH).exists()
    by_id = {e["xembody/episode_id"]: e for e in episodes}
    seen = 0
    for split in ("train", "val", "test"):
        for ep in tfds.as_numpy(builder.as_dataset(split=split, shuffle_files=False)):
            steps = ep["steps"]
            action = np.stack([s["action"] for s in steps])
            state = np.stack([s["observation"]["state"] for s in steps])
            e = by_id[ep["episode_metadata"]["episode_id"].decode()]
            rows = slice(e["dataset_from_index"], e["dataset_to_index"])
            assert e["length"] == len(action)
            np.testing.assert_array_equal(lr.column_array(data, "action")[rows], action)
            np.testing.assert_array_equal(lr.column_array(data, "observation.state")[rows], state)
            assert np.abs(action[-1, :6]).max() > 0  # an executed motion, no placeholder
            np.testing.assert_array_equal(e[lr.FINAL_STATE], ep["episode_metadata"]["final_state"])
            seen += 1
    assert seen == len(episodes)


def test_pooled_exports_hold_both_robots(exports: dict[str, Path]) -> None:
    for name in ("img_all", "lowdim_all"):
        info, stats, data, episodes = _read(exports[name])
        assert info["robot_type"] == "mixed:panda+ur5e"
        assert sorted({e["xembody/embodiment"] for e in episodes}) == list(ROBOTS)
        mask = lr.column_array(data, "joint_state_mask")
        dof = np.repeat([e["xembody/dof"] for e in episodes], [e["length"] for e in episodes])
        np.testing.assert_array_equal(mask.sum(axis=1), dof)
        # the column only the 7-DoF panda has: its statistics are the panda's values alone
        joints = lr.column_array(data, "observation.joint_state")
        panda = dof == 7
        np.testing.assert_allclose(
            stats["observation.joint_state"]["mean"][6], joints[panda, 6].mean(), atol=1e-6
        )
