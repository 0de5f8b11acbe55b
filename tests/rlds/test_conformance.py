"""Conformance with the consumers (Octo, OpenVLA via dlimp), on a dataset built from real
recordings: a few Lift episodes collected in robosuite on panda and ur5e (3 sessions each, so
every split has episodes), once with cameras and once with the images left out.

Nothing of the consumers is re-implemented. The dataset is read as dlimp reads it
(``DLataset.from_rlds``: ``builder.as_dataset(decoders={"steps": tfds.decode.SkipDecoding()})``,
no TFDS decoding of the steps) from a ``tfds.builder_from_directory`` (a process without
xembody), and the split Octo and OpenVLA compute statistics from (``split="all"``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from small_build import leaves

from xembody.collect.recording import RecordingWriter, list_recordings, read_episode, read_header
from xembody.rlds.statistics import CONSUMER_FIELDS

ROBOTS = ("panda", "ur5e")
SESSIONS = 3
IMAGE = 24
TEXT_FEATURES = ("language_instruction",)
IMAGE_FEATURES = ("observation/image", "observation/wrist_image")


@pytest.fixture(scope="module")
def raw(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from xembody.collect.collector import CollectConfig, collect
    from xembody.collect.worker import WorkerOptions

    out = tmp_path_factory.mktemp("conformance_raw")
    options = WorkerOptions(
        image_size=IMAGE, cameras=("image", "wrist_image"), failure_fraction=0.0,
        record_sim_state=False,
    )  # fmt: skip
    config = CollectConfig(
        tasks=("Lift",), robots=ROBOTS, episodes=SESSIONS, sessions=SESSIONS, workers=1,
        out=str(out), options=options, seed=5,
    )  # fmt: skip
    assert collect(config, progress=False).recorded == SESSIONS * len(ROBOTS)
    return out


@pytest.fixture(scope="module")
def raw_lowdim(raw: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same episodes without camera frames (as `xembody collect` writes a lowdim run)."""
    import dataclasses

    out = tmp_path_factory.mktemp("conformance_lowdim")
    for path in list_recordings(raw):
        header = read_header(path)
        session = int(path.stem.split("_")[1])
        with RecordingWriter.for_session(out, header.robot, header.task, session) as writer:
            for episode_id in header.episode_ids:
                episode = read_episode(path, episode_id, images=False, sim=False)
                writer.append(dataclasses.replace(episode, images={}))
    return out


def _build(raw: Path, data: Path, configs: list[str]) -> dict[str, Path]:
    import tensorflow_datasets as tfds

    from xembody.rlds.build import build

    tfds.disable_progress_bar()
    summary = build(raw, data_dir=data, configs=configs)
    return {r.config: r.version_dir for r in summary.results}


@pytest.fixture(scope="module")
def built(raw: Path, raw_lowdim: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    dirs = _build(raw, tmp_path_factory.mktemp("conformance_tfds"), ["all", "panda"])
    lowdim = _build(raw_lowdim, tmp_path_factory.mktemp("conformance_lowdim_tfds"), ["all"])
    return {**dirs, "lowdim/all": lowdim["all"]}


def _dlimp_read(version_dir: Path, split: str) -> list[dict[str, Any]]:
    """Episodes as dlimp's ``from_rlds`` reads them (its call, its read config: shuffled files,
    autotuned interleave): steps undecoded, as numpy."""
    import tensorflow as tf
    import tensorflow_datasets as tfds

    builder = tfds.builder_from_directory(str(version_dir))
    ds = builder.as_dataset(
        split=split,
        shuffle_files=True,
        decoders={"steps": tfds.decode.SkipDecoding()},
        read_config=tfds.ReadConfig(
            skip_prefetch=True,
            num_parallel_calls_for_interleave_files=tf.data.AUTOTUNE,
            interleave_cycle_length=tf.data.AUTOTUNE,
        ),
    )
    return list(tfds.as_numpy(ds))


CONFIGS = ("all", "panda", "lowdim/all")


@pytest.mark.parametrize("config", CONFIGS)
def test_every_step_feature_is_numeric_or_an_image(built: dict[str, Path], config: str) -> None:
    import tensorflow as tf

    episodes = _dlimp_read(built[config], "all")
    assert episodes
    for episode in episodes:
        steps = leaves(episode["steps"])
        lengths = {np.asarray(v).shape[0] for v in steps.values()}
        assert len(lengths) == 1, lengths  # every step feature has the trajectory's length
        for name, value in steps.items():
            value = np.asarray(value)
            if name in IMAGE_FEATURES:
                assert value.dtype == object  # PNG bytes, for the consumer to decode
                pixels = tf.io.decode_png(value[0]).numpy()
                assert pixels.dtype == np.uint8 and pixels.shape == (IMAGE, IMAGE, 3), name
            elif name in TEXT_FEATURES:
                assert value.dtype == object and value[0] == b"pick up the red cube"
            else:
                assert np.issubdtype(value.dtype, np.number) or value.dtype == np.bool_, (
                    f"{name}: {value.dtype} reaches dlimp undecoded"
                )
                assert value.dtype != np.float64, name
        if config == "lowdim/all":
            assert not [n for n in steps if n in IMAGE_FEATURES]  # no black frames: no feature
        else:
            assert set(IMAGE_FEATURES) <= set(steps)


def test_the_consumers_standardize_fn_gives_their_layout(built: dict[str, Path]) -> None:
    import tensorflow as tf

    from xembody.rlds.oxe import build_cameras, oxe_dataset_config, standardize

    (episode, *_) = _dlimp_read(built["all"], "train[:1]")
    traj = tf.nest.map_structure(tf.convert_to_tensor, episode["steps"])
    out = standardize(traj)
    T = int(traj["action"].shape[0])
    assert out["observation"]["proprio"].dtype == tf.float32
    assert out["observation"]["proprio"].shape == (T, 8)
    assert out["action"].dtype == tf.float32 and out["action"].shape == (T, 7)
    keys = oxe_dataset_config(build_cameras(built["all"]))["image_obs_keys"]
    assert keys == {"primary": "image", "secondary": None, "wrist": "wrist_image"}
    for old in (k for k in keys.values() if k is not None):
        assert out["observation"][old].dtype == tf.string
    lowdim = oxe_dataset_config(build_cameras(built["lowdim/all"]))["image_obs_keys"]
    assert lowdim == {"primary": None, "secondary": None, "wrist": None}


@pytest.mark.parametrize("config", CONFIGS)
def test_split_all_holds_every_episode_once(built: dict[str, Path], config: str) -> None:
    import tensorflow_datasets as tfds

    version_dir = built[config]
    info = tfds.builder_from_directory(str(version_dir)).info
    assert sorted(info.splits) == ["test", "train", "val"]

    def ids(split: str) -> list[str]:
        return [
            e["episode_metadata"]["episode_id"].decode() for e in _dlimp_read(version_dir, split)
        ]

    every = ids("all")
    assert len(every) == len(set(every)) == sum(s.num_examples for s in info.splits.values())
    assert len(every) == SESSIONS * (len(ROBOTS) if config != "panda" else 1)
    parts = {s: ids(s) for s in ("train", "val", "test")}
    assert sorted(every) == sorted(parts["train"] + parts["val"] + parts["test"])
    views = json.loads((version_dir / "metadata.json").read_text())["split_views"]
    assert set(views) == ({"mini"} if config == "panda" else {"mini", "test_panda", "test_ur5e"})
    mini = ids(views["mini"]["split"])  # a TFDS slice of train
    assert set(mini) <= set(parts["train"]) and len(mini) < len(parts["train"]) + 1
    if config != "panda":
        for robot in ROBOTS:
            assert views[f"test_{robot}"] == {"split": "test", "embodiment": robot}
            assert [e for e in parts["test"] if e.startswith(f"{robot}/")]


@pytest.mark.parametrize("config", CONFIGS)
def test_statistics_file_is_the_consumer_layout_and_equals_train(
    built: dict[str, Path], config: str
) -> None:
    version_dir = built[config]
    stats = json.loads((version_dir / "dataset_statistics.json").read_text())
    assert sorted(stats) == ["action", "num_trajectories", "num_transitions", "proprio"]
    for key in ("action", "proprio"):
        assert sorted(stats[key]) == sorted(CONSUMER_FIELDS)
    # the consumers' mask: normalize the motion, not the gripper opening
    assert stats["action"]["mask"] == [True] * 6 + [False]
    assert stats["proprio"]["mask"] == [True] * 8
    train = _dlimp_read(version_dir, "train")
    actions = np.concatenate([e["steps"]["action"] for e in train]).astype(np.float64)
    proprio = np.concatenate([e["steps"]["observation"]["state"] for e in train]).astype(np.float64)
    assert stats["num_trajectories"] == len(train)
    assert stats["num_transitions"] == actions.shape[0]
    assert len(train) < len(_dlimp_read(version_dir, "all"))  # train only, not split="all"
    for key, data in (("action", actions), ("proprio", proprio)):
        expected = {
            "mean": data.mean(0), "std": data.std(0), "max": data.max(0), "min": data.min(0),
            "q01": np.quantile(data, 0.01, axis=0), "q99": np.quantile(data, 0.99, axis=0),
            "p01": np.quantile(data, 0.01, axis=0), "p99": np.quantile(data, 0.99, axis=0),
        }  # fmt: skip
        for field, value in expected.items():
            np.testing.assert_allclose(stats[key][field], value, rtol=0, atol=1e-6, err_msg=field)
    # the gripper opening is an absolute {0..1} target, so it stays out of normalization
    assert set(np.unique(actions[:, 6])) <= {0.0, 1.0}


def test_state_is_fk_of_the_stored_joint_state(built: dict[str, Path]) -> None:
    from xembody.normalize.state import state_from_joints
    from xembody.robots.registry import load_registry

    registry = load_registry()
    for episode in _dlimp_read(built["all"], "all"):
        robot = episode["episode_metadata"]["embodiment"].decode()
        config = registry[robot]
        obs = episode["steps"]["observation"]
        q = obs["joint_state"][:, : config.dof].astype(np.float64)  # float32 as stored
        assert obs["joint_state"].dtype == np.float32
        meta = episode["episode_metadata"]
        episode_id = int(meta["episode_id"].decode().rsplit("_", 1)[1])
        native = read_episode(meta["file_path"].decode(), episode_id, images=False, sim=False)
        fk = state_from_joints(config, q, native.gripper_qpos)
        state = obs["state"].astype(np.float64)
        assert np.max(np.abs(state[:, :3] - fk[:, :3])) < 1e-5  # metres
        assert np.max(np.abs(state[:, 3:7] - fk[:, 3:7])) < 1e-5  # same sign rule, no flip
        # the hemisphere rule around gripper-down: q . q_ref >= 0 and no sign change
        assert np.all(state[:, 3] >= -1e-6)
        assert np.all(np.sum(state[1:, 3:7] * state[:-1, 3:7], axis=1) > 0)
        assert episode["episode_metadata"]["start"].decode() == "canonical"


#: The validator's checks of what this file is about (splits, features, statistics, state).
CONSUMER_CHECKS = (
    "structure.features",
    "structure.splits",
    "structure.statistics",
    "structure.oxe_stats",
    "numbers.quaternion",
    "physics.fk",
)


def test_validator_passes_the_real_build(built: dict[str, Path]) -> None:
    from xembody.validate import validate_dataset

    for key in ("all", "lowdim/all"):
        data_dir = built[key].parents[2]
        report = validate_dataset("xdemo/all", data_dir)
        for check in CONSUMER_CHECKS:
            findings = report.select(check)
            assert findings, check
            assert all(f.severity == "info" for f in findings), report.table(verbose=False)


def test_dataset_kwargs_point_at_the_build(built: dict[str, Path]) -> None:
    from xembody.rlds.oxe import octo_dataset_kwargs, openvla_dataset_kwargs, standardize

    data_dir = built["all"].parents[2]
    octo = octo_dataset_kwargs("all", data_dir)
    assert octo["name"] == "xdemo/all" and Path(octo["dataset_statistics"]).exists()
    assert octo["standardize_fn"] == {
        "module": "xembody.rlds.oxe", "name": "standardize", "args": (), "kwargs": {},
    }  # fmt: skip
    assert octo["proprio_obs_key"] == "proprio" and octo["language_key"] == "language_instruction"
    openvla = openvla_dataset_kwargs("all", data_dir)
    assert openvla["standardize_fn"] is standardize and openvla["state_obs_keys"] == ["state"]
    assert openvla["absolute_action_mask"] == [False] * 6 + [True]


def test_lerobot_export_without_cameras(built: dict[str, Path], tmp_path: Path) -> None:
    """A camera-less pooled export has what LeRobot's ACT/Diffusion need besides the robot state."""
    from xembody.interchange import lerobot_format as lr
    from xembody.interchange.lerobot_export import export_lerobot

    data_dir = built["lowdim/all"].parents[2]
    summary = export_lerobot("xdemo/all", tmp_path / "lr", data_dir=data_dir, split="all")
    assert summary.cameras == () and summary.num_episodes == SESSIONS * len(ROBOTS)
    info = json.loads((tmp_path / "lr" / lr.INFO_PATH).read_text())
    features = info["features"]
    assert not [k for k, f in features.items() if f["dtype"] in ("image", "video")]
    assert features["observation.environment_state"]["shape"] == [7]  # the Lift cube's pose
    # every observation.* key is a float feature LeRobot can normalize
    assert {f["dtype"] for k, f in features.items() if k.startswith("observation.")} == {"float32"}
    stats = json.loads((tmp_path / "lr" / lr.STATS_PATH).read_text())
    assert not [k for k, f in features.items() if f["dtype"] == "bool" and k in stats]
    data = lr.read_parquet_dir(tmp_path / "lr", "data")
    env = lr.column_array(data, "observation.environment_state").astype(np.float64)
    np.testing.assert_allclose(
        stats["observation.environment_state"]["mean"], env.mean(0), atol=1e-6
    )  # float64, as the export computes them (a float32 mean is off by ~1e-6)
    assert stats["action"]["count"] == [data.num_rows] == [summary.num_frames]


def test_openvla_kwargs_normalize_with_bounds_q99_and_the_registry_entry_has_the_builds_cameras(
    built: dict[str, Path],
) -> None:
    """docs/consumers.md: OpenVLA's kwargs give BOUNDS_Q99 (its default, NORMAL, sends the motion
    to about +-11 std, which its ActionTokenizer clips), one camera; the OXE entry of a build
    without cameras maps every camera to None (verbatim, no KeyError: 'image')."""
    from xembody.rlds.oxe import (
        OPENVLA_NORMALIZATION,
        dataset_statistics_path,
        openvla_dataset_kwargs,
        oxe_registry_entry,
    )

    for key, primary in (("all", "image"), ("lowdim/all", None)):
        data_dir = built[key].parents[2]
        kwargs = openvla_dataset_kwargs("all", data_dir)
        assert kwargs["action_proprio_normalization_type"] == OPENVLA_NORMALIZATION == "bounds_q99"
        assert kwargs["image_obs_keys"] == {"primary": primary}
        for consumer in ("octo", "openvla"):
            entry = oxe_registry_entry("all", data_dir, consumer=consumer)
            assert entry["image_obs_keys"]["primary"] == primary
            assert entry["image_obs_keys"]["wrist"] == (primary and "wrist_image")
        assert Path(dataset_statistics_path("all", data_dir)).is_file()
        # BOUNDS_Q99 as OpenVLA computes it, on the train actions: motion in [-1, 1]
        stats = json.loads(Path(kwargs["dataset_statistics"]).read_text())["action"]
        q01, q99 = np.asarray(stats["q01"]), np.asarray(stats["q99"])
        actions = np.concatenate([e["action"] for e in _numeric_episodes(built[key], "train")])
        normalized = np.clip(2 * (actions - q01) / (q99 - q01 + 1e-8) - 1, -1, 1)[:, :6]
        assert normalized.min() >= -1 and normalized.max() <= 1
        inside = np.mean(np.abs(2 * (actions - q01) / (q99 - q01 + 1e-8) - 1)[:, :6] <= 1)
        assert inside >= 0.9  # q01..q99: the clip touches the tails only


def _numeric_episodes(version_dir: Path, split: str) -> list[dict[str, np.ndarray]]:
    import tensorflow_datasets as tfds

    builder = tfds.builder_from_directory(str(version_dir))
    out = []
    for ep in tfds.as_numpy(builder.as_dataset(split=split)):
        out.append({"action": np.stack([s["action"] for s in ep["steps"]])})
    return out


def test_every_build_has_its_embodiment_card_and_the_exports_carry_it(
    built: dict[str, Path], tmp_path: Path
) -> None:
    """embodiment.json (xembody.normalize.card's format) in every config's version directory,
    naming the config, its robots and the build's cameras; the LeRobot export carries it."""
    from xembody.interchange import lerobot_format as lr
    from xembody.interchange.lerobot_export import export_lerobot
    from xembody.normalize.card import CARD_FILE, load_card
    from xembody.rlds.oxe import build_cameras

    for key, robots in (("all", ROBOTS), ("panda", ("panda",)), ("lowdim/all", ROBOTS)):
        card = load_card(built[key] / CARD_FILE)
        assert card.name == f"xdemo/{key.rsplit('/', 1)[-1]}"
        assert tuple(r.name for r in card.robots) == robots
        assert tuple(card.cameras) == build_cameras(built[key])
        assert all(len(r.urdf_sha256) == 64 for r in card.robots)
    export_lerobot("xdemo/panda", tmp_path / "lr", data_dir=built["panda"].parents[2])
    carried = (tmp_path / "lr" / lr.EMBODIMENT_PATH).read_bytes()
    assert carried == (built["panda"] / CARD_FILE).read_bytes()


def test_lerobot_export_writes_one_split_train_by_default(
    built: dict[str, Path], tmp_path: Path
) -> None:
    """lerobot-train 0.4.4 trains on every episode of the directory: the default export holds
    the train split only, and info.json splits says so; --split val/test/all on request."""
    from xembody.interchange import lerobot_format as lr
    from xembody.interchange.lerobot_export import export_lerobot

    data_dir = built["lowdim/all"].parents[2]
    counts = {s: len(_numeric_episodes(built["lowdim/all"], s)) for s in ("train", "val", "test")}
    for split in ("train", "val", "test", "all"):
        out = tmp_path / split
        kwargs = {} if split == "train" else {"split": split}
        summary = export_lerobot("xdemo/all", out, data_dir=data_dir, **kwargs)
        info = json.loads((out / lr.INFO_PATH).read_text())
        xmeta = json.loads((out / lr.XEMBODY_META_PATH).read_text())
        assert xmeta["split"] == split
        if split == "all":
            n = sum(counts.values())
            assert list(info["splits"]) == [s for s in ("train", "val", "test") if counts[s]]
        else:
            n = counts[split]
            assert info["splits"] == {split: f"0:{n}"} and list(xmeta["splits"]) == [split]
        assert summary.num_episodes == info["total_episodes"] == n
        episodes = lr.read_parquet_dir(out, lr.EPISODES_DIR).to_pylist()
        assert {e["xembody/split"] for e in episodes} == (
            {s for s in counts if counts[s]} if split == "all" else {split}
        )
