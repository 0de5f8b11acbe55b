"""The ``xdemo`` builder end to end: build from synthetic recordings of a 7-DoF and a 6-DoF robot,
load in a fresh process without xembody, check splits, statistics, quarantine, RLDS/Octo layout,
and that a failed build keeps the previous version."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
from small_build import fail_make_example

from xembody.collect.recording import RecordingWriter, read_episode
from xembody.errors import DatasetError, RecordingError, UnknownEmbodimentError
from xembody.rlds.features import RAW_ACTION_DIM
from xembody.rlds.splits import assign_sessions
from xembody.rlds.synthetic import synthetic_episode, write_synthetic_recordings
from xembody.rlds.version import XDEMO_VERSION
from xembody.robots.registry import load_registry

ROBOTS = ("panda", "ur5e")  # 7-DoF and 6-DoF
SESSIONS, EPISODES, STEPS, IMAGE = 5, 2, 8, 12


@pytest.fixture(scope="module")
def raw_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    registry = load_registry()
    raw = tmp_path_factory.mktemp("raw")
    write_synthetic_recordings(
        raw, [registry["panda"]], sessions=SESSIONS, episodes=EPISODES, steps=STEPS, image_size=20
    )
    # the 6-DoF robot records no wrist camera: its wrist_image must be zeros
    write_synthetic_recordings(
        raw,
        [registry["ur5e"]],
        sessions=SESSIONS,
        episodes=EPISODES,
        steps=STEPS,
        image_size=20,
        wrist=False,
    )
    # bad episodes: NaN joints, a joint beyond its limit, and a truncated file
    with h5py.File(raw / "panda" / "lift" / "session_1.h5", "r+") as f:
        f["episode_1/joint_positions"][3, 0] = np.nan
    ur5e = registry["ur5e"]
    bad = synthetic_episode(ur5e, task="lift", session=SESSIONS, episode_id=0, steps=STEPS)
    q = bad.joint_positions.copy()
    q[2, 1] = ur5e.joint_limits[1][1] + 0.5
    with RecordingWriter.for_session(raw, "ur5e", "lift", SESSIONS) as w:
        w.append(synthetic_episode(ur5e, session=SESSIONS, episode_id=1, steps=STEPS, wrist=False))
        w.append(dataclasses.replace(bad, joint_positions=q))
    good = raw / "panda" / "lift" / "session_0.h5"
    (raw / "panda" / "lift" / f"session_{SESSIONS}.h5").write_bytes(
        good.read_bytes()[: good.stat().st_size // 2]
    )
    return raw


@pytest.fixture(scope="module")
def built(raw_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    import tensorflow_datasets as tfds

    from xembody.rlds.build import build

    tfds.disable_progress_bar()
    data = tmp_path_factory.mktemp("tfds")
    summary = build(
        raw_dir, data_dir=data, configs=["all", "ur5e"], image_size=IMAGE,
        on_bad_recording="quarantine",
    )  # fmt: skip
    return {"data": data, "summary": summary}


LOADER = textwrap.dedent(
    """
    import importlib.util, json, pathlib, sys, types
    import numpy as np
    import tensorflow as tf
    import tensorflow_datasets as tfds
    data_dir = sys.argv[1]
    out = {"configs": {}}
    for config in ("all", "ur5e"):
        builder = tfds.builder(f"xdemo/{config}", data_dir=data_dir)
        info = {"builder": type(builder).__name__, "splits": {}, "metadata": sorted(builder.info.metadata)}
        for split in builder.info.splits:
            ds = tfds.load(f"xdemo/{config}", data_dir=data_dir, split=split)
            episodes = []
            for ep in ds:
                md = {k: v.numpy() for k, v in ep["episode_metadata"].items()}
                md = {k: v.decode() if isinstance(v, bytes) else v.tolist() for k, v in md.items()}
                steps = list(ep["steps"])
                md["num_steps"] = len(steps)
                md["flags"] = [[bool(s[f]) for s in steps] for f in ("is_first", "is_last", "is_terminal")]
                md["action"] = np.stack([s["action"].numpy() for s in steps]).tolist()
                md["state"] = np.stack([s["observation"]["state"].numpy() for s in steps]).tolist()
                md["joint_state"] = np.stack([s["observation"]["joint_state"].numpy() for s in steps]).tolist()
                md["raw_action"] = np.stack([s["raw_action"].numpy() for s in steps]).tolist()
                md["wrist_max"] = (
                    int(max(int(tf.reduce_max(s["observation"]["wrist_image"])) for s in steps))
                    if "wrist_image" in steps[0]["observation"] else None
                )
                md["image_max"] = int(max(int(tf.reduce_max(s["observation"]["image"])) for s in steps))
                md["instruction"] = steps[0]["language_instruction"].numpy().decode()
                if "joint_state_mask" in steps[0]["observation"]:
                    md["mask"] = steps[0]["observation"]["joint_state_mask"].numpy().tolist()
                episodes.append(md)
            info["splits"][split] = episodes
        info["views"] = {}
        for view, spec in builder.info.metadata["split_views"].items():
            ds = tfds.load(f"xdemo/{config}", data_dir=data_dir, split=spec["split"])
            if "embodiment" in spec:  # the documented filter
                ds = ds.filter(lambda e: e["episode_metadata"]["embodiment"] == spec["embodiment"])
            info["views"][view] = [ep["episode_metadata"]["episode_id"].numpy().decode() for ep in ds]
        info["view_specs"] = builder.info.metadata["split_views"]
        ds = tfds.load(f"xdemo/{config}", data_dir=data_dir, split="all")
        info["all_ids"] = [ep["episode_metadata"]["episode_id"].numpy().decode() for ep in ds]
        spec = tfds.load(f"xdemo/{config}", data_dir=data_dir, split="train").element_spec
        steps = spec["steps"].element_spec
        info["spec"] = {
            "image": [steps["observation"]["image"].dtype.name, steps["observation"]["image"].shape.as_list()],
            "wrist_image": [steps["observation"]["wrist_image"].dtype.name, steps["observation"]["wrist_image"].shape.as_list()] if "wrist_image" in steps["observation"] else None,
            "state": [steps["observation"]["state"].dtype.name, steps["observation"]["state"].shape.as_list()],
            "joint_state": [steps["observation"]["joint_state"].dtype.name, steps["observation"]["joint_state"].shape.as_list()],
            "action": [steps["action"].dtype.name, steps["action"].shape.as_list()],
            "raw_action": [steps["raw_action"].dtype.name, steps["raw_action"].shape.as_list()],
            "language_instruction": [steps["language_instruction"].dtype.name, []],
            "reward": [steps["reward"].dtype.name, []],
            "is_first": [steps["is_first"].dtype.name, []],
        }
        out["configs"][config] = info
    # Octo / dlimp style: trajectories as dicts of tensors, images decoded by the loader
    builder = tfds.builder("xdemo/all", data_dir=data_dir)
    ds = builder.as_dataset(split="train", decoders={"steps": tfds.decode.SkipDecoding()})
    traj = next(iter(ds))["steps"]
    image = tf.io.decode_image(traj["observation"]["image"][0], expand_animations=False)
    out["octo"] = {"image": [image.dtype.name, image.shape.as_list()],
                   "action": [traj["action"].dtype.name, traj["action"].shape.as_list()],
                   "language_instruction": traj["language_instruction"].dtype.name}
    # The rlds library's transformations. rlds/__init__ imports rlds.transformations.pattern, which
    # needs dm-reverb (no build for TF 2.17); load the pure-TF modules without that __init__.
    root = pathlib.Path(importlib.util.find_spec("rlds").origin).parent
    for name, path in (("rlds", root), ("rlds.transformations", root / "transformations")):
        module = types.ModuleType(name)
        module.__path__ = [str(path)]
        sys.modules[name] = module
    from rlds import rlds_types
    from rlds.transformations import flexible_batch, nested_ops
    episodes = tfds.load("xdemo/all", data_dir=data_dir, split="train")
    out["rlds"] = {
        "lengths": [int(nested_ops.episode_length(e[rlds_types.STEPS])) for e in episodes],
        "sum": {k: float(v) for k, v in nested_ops.sum_dataset(
            episodes.flat_map(lambda e: e[rlds_types.STEPS]),
            lambda s: {"steps": tf.constant(1.0), "first": tf.cast(s[rlds_types.IS_FIRST], tf.float32)},
        ).items()},
        "batch": next(iter(flexible_batch.batch(
            episodes.flat_map(lambda e: e[rlds_types.STEPS]).map(lambda s: {"a": s["action"]}),
            size=4, shift=4, drop_remainder=True)))["a"].shape.as_list(),
    }
    out["xembody_imported"] = any(m == "xembody" or m.startswith("xembody.") for m in sys.modules)
    print("JSON" + json.dumps(out))
    """
)


@pytest.fixture(scope="module")
def loaded(built: dict[str, Any]) -> dict[str, Any]:
    """Everything read back by a fresh process that never imports xembody."""
    proc = subprocess.run(
        [sys.executable, "-c", LOADER, str(built["data"])],
        capture_output=True,
        text=True,
        cwd="/",
        env={"TF_CPP_MIN_LOG_LEVEL": "3", "PATH": "/usr/bin:/bin"},
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = next(l for l in proc.stdout.splitlines() if l.startswith("JSON"))
    return json.loads(line[4:])


def _episodes(loaded: dict[str, Any], config: str, split: str) -> list[dict[str, Any]]:
    return loaded["configs"][config]["splits"][split]


def test_fresh_process_loads_without_xembody(loaded: dict[str, Any]) -> None:
    assert loaded["xembody_imported"] is False
    for config in ("all", "ur5e"):
        info = loaded["configs"][config]
        assert info["builder"] == "ReadOnlyBuilder"
        for key in ("statistics", "action_bounds", "conventions", "wrist_camera"):
            assert key in info["metadata"]
    spec = loaded["configs"]["all"]["spec"]
    assert spec["image"] == ["uint8", [IMAGE, IMAGE, 3]]
    assert spec["wrist_image"] == ["uint8", [IMAGE, IMAGE, 3]]
    assert spec["state"] == ["float32", [8]]
    assert spec["action"] == ["float32", [7]]
    assert spec["joint_state"] == ["float32", [7]]  # padded to the registry's max DoF
    assert spec["raw_action"] == ["float32", [RAW_ACTION_DIM]]
    assert spec["language_instruction"][0] == "string"
    assert spec["reward"][0] == "float32" and spec["is_first"][0] == "bool"
    assert loaded["configs"]["ur5e"]["spec"]["joint_state"] == ["float32", [6]]
    # ur5e records no eye-in-hand camera: its own config has no wrist_image feature at all
    assert loaded["configs"]["ur5e"]["spec"]["wrist_image"] is None


def test_octo_and_rlds_compatibility(loaded: dict[str, Any]) -> None:
    assert loaded["octo"]["image"] == ["uint8", [IMAGE, IMAGE, 3]]
    assert loaded["octo"]["action"][0] == "float32" and loaded["octo"]["action"][1][1] == 7
    assert loaded["octo"]["language_instruction"] == "string"
    train = _episodes(loaded, "all", "train")
    assert loaded["rlds"]["lengths"] == [e["num_steps"] for e in train]
    assert loaded["rlds"]["sum"] == {"steps": float(STEPS * len(train)), "first": len(train)}
    assert loaded["rlds"]["batch"] == [4, 7]


def test_splits_by_session(loaded: dict[str, Any]) -> None:
    splits = loaded["configs"]["all"]["splits"]
    sessions = {s: {e["session_id"] for e in splits[s]} for s in ("train", "val", "test")}
    assert not (sessions["train"] & sessions["val"] or sessions["train"] & sessions["test"])
    assert not sessions["val"] & sessions["test"]
    every = {
        (e["embodiment"], e["session_id"]) for s in ("train", "val", "test") for e in splits[s]
    }
    expected = assign_sessions(every)
    for split, ids in sessions.items():
        assert all(expected[s] == split for s in ids)
    # only train/val/test are TFDS splits: split="all" holds every episode once
    assert sorted(splits) == ["test", "train", "val"]
    views = loaded["configs"]["all"]["views"]
    assert sorted(views) == ["mini", "test_panda", "test_ur5e"]
    for robot in ROBOTS:  # 5 good sessions per robot: every split holds one of each robot
        assert {e["embodiment"] for e in splits["train"]} >= {robot}
        per_robot_test = views[f"test_{robot}"]
        assert set(per_robot_test) == {
            e["episode_id"] for e in splits["test"] if e["embodiment"] == robot
        }
        assert per_robot_test
    train_ids = {e["episode_id"] for e in splits["train"]}
    specs = loaded["configs"]["all"]["view_specs"]
    assert specs["test_panda"] == {"split": "test", "embodiment": "panda"}
    assert specs["mini"]["split"] == f"train[:{len(views['mini'])}]"
    mini = views["mini"]
    assert set(mini) <= train_ids and len(mini) >= 2 * len(ROBOTS)
    # the shortest stored-order prefix with 2 episodes of each robot: one fewer lacks one
    counts = [sum(m.startswith(f"{r}/") for m in mini) for r in ROBOTS]
    assert min(counts) == 2 and sum(m.startswith(mini[-1].split("/")[0] + "/") for m in mini) == 2
    order = [e["episode_id"] for e in splits["train"]]  # read with shuffle_files=False
    assert set(order[: len(mini)]) == set(mini)
    every_id = [e["episode_id"] for s in ("train", "val", "test") for e in splits[s]]
    assert sorted(loaded["configs"]["all"]["all_ids"]) == sorted(every_id)
    assert len(set(every_id)) == len(every_id)
    # the per-embodiment config uses the same rule, so the same sessions
    ur5e = loaded["configs"]["ur5e"]["splits"]
    assert {e["session_id"] for e in ur5e["test"]} == {
        m.rsplit("/", 1)[0] for m in views["test_ur5e"]
    }
    assert sorted(loaded["configs"]["ur5e"]["views"]) == ["mini"]


def test_step_flags_state_action_and_images(loaded: dict[str, Any], raw_dir: Path) -> None:
    from xembody.normalize.actions import actions_from_joints
    from xembody.normalize.scaling import ActionScaler
    from xembody.normalize.state import state_from_joints

    registry = load_registry()
    for split, episodes in loaded["configs"]["all"]["splits"].items():
        for e in episodes:
            first, last, terminal = e["flags"]
            assert first == [True] + [False] * (e["num_steps"] - 1), split
            assert last == [False] * (e["num_steps"] - 1) + [True]
            assert terminal == [False] * (e["num_steps"] - 1) + [e["terminated"]]
            assert e["mask"] == [True] * e["dof"] + [False] * (7 - e["dof"])
            assert e["image_max"] > 0
            assert (e["wrist_max"] > 0) == e["has_wrist_image"] == (e["embodiment"] == "panda")
            assert e["instruction"] == "lift"
    e = _episodes(loaded, "all", "train")[0]
    config = registry[e["embodiment"]]
    episode_id = int(e["episode_id"].rsplit("_", 1)[1])
    native = read_episode(e["file_path"], episode_id)
    assert Path(e["file_path"]).is_relative_to(raw_dir)
    joint_state = np.asarray(e["joint_state"], dtype=np.float32)
    np.testing.assert_array_equal(
        joint_state[:, : config.dof], native.joint_positions.astype(np.float32)
    )  # float32: the recorded joints rounded once
    state = state_from_joints(config, native.joint_positions, native.gripper_qpos)
    stored = np.asarray(e["state"])
    np.testing.assert_allclose(stored[:, :3], state[:, :3], atol=1e-6)
    # same rotation; the sign follows q . q_ref >= 0 (q_ref = [1, 0, 0, 0])
    assert np.all(stored[:, 3] >= -1e-6)
    np.testing.assert_allclose(np.abs(np.sum(stored[:, 3:7] * state[:, 3:7], axis=1)), 1, atol=1e-6)
    # state = FK(stored float32 joint_state) to 1e-5 m and 1e-5 rad
    refk = state_from_joints(
        config, joint_state[:, : config.dof].astype(np.float64), native.gripper_qpos
    )
    np.testing.assert_allclose(stored[:, :3], refk[:, :3], atol=1e-5)
    np.testing.assert_allclose(np.abs(np.sum(stored[:, 3:7] * refk[:, 3:7], axis=1)), 1, atol=1e-5)
    # every action is the executed motion: the last one's to the pose it reached (final/)
    assert native.final_joint_positions is not None
    raw = actions_from_joints(
        config,
        np.concatenate([native.joint_positions, native.final_joint_positions[None]]),
        np.concatenate([native.gripper_qpos, native.final_gripper_qpos[None]]),
        gripper_open=np.concatenate([native.common_action[:, 6], native.common_action[-1:, 6]]),
    )
    expected = ActionScaler().scale(raw).scaled
    action = np.asarray(e["action"])
    assert action.shape == (native.num_steps, 7)
    np.testing.assert_allclose(action, expected, atol=1e-6)
    assert np.abs(action[-1, :6]).max() > 1e-3  # no zero-motion placeholder
    assert action[-1, 6] == pytest.approx(native.common_action[-1, 6])
    final_state = state_from_joints(
        config, native.final_joint_positions[None], native.final_gripper_qpos[None]
    )[0]
    np.testing.assert_allclose(e["final_state"], final_state, atol=1e-6)
    np.testing.assert_array_equal(
        np.asarray(e["final_joint_state"], np.float32)[: config.dof],
        native.final_joint_positions.astype(np.float32),
    )
    assert len(e["final_joint_state"]) == joint_state.shape[1]  # padded like joint_state
    raw = np.asarray(e["raw_action"])
    width = native.raw_action.shape[1]
    assert raw.shape == (e["num_steps"], RAW_ACTION_DIM) and e["raw_action_dim"] == width
    np.testing.assert_array_equal(raw[:, :width], native.raw_action.astype(np.float32))
    np.testing.assert_array_equal(raw[:, width:], 0.0)
    assert e["start"] == native.meta.start
    assert not np.allclose(action[:-1, :6], native.common_action[:-1, :6])  # recomputed


def test_statistics_files(built: dict[str, Any], loaded: dict[str, Any]) -> None:
    from xembody.rlds.statistics import read_xembody_statistics

    version_dir = built["data"] / "xdemo" / "all" / XDEMO_VERSION
    # the consumers' file: exactly Octo/OpenVLA's layout, over train
    consumer = json.loads((version_dir / "dataset_statistics.json").read_text())
    assert sorted(consumer) == ["action", "num_trajectories", "num_transitions", "proprio"]
    train = _episodes(loaded, "all", "train")
    actions = np.concatenate([e["action"] for e in train])
    states = np.concatenate([e["state"] for e in train])
    assert consumer["num_trajectories"] == len(train)
    assert consumer["num_transitions"] == len(actions)
    assert consumer["action"]["mask"] == [True] * 6 + [False]
    assert consumer["proprio"]["mask"] == [True] * 8
    for key, data in (("action", actions), ("proprio", states)):
        np.testing.assert_allclose(consumer[key]["mean"], data.mean(0), atol=1e-6)
        np.testing.assert_allclose(consumer[key]["std"], data.std(0), atol=1e-6)
        np.testing.assert_allclose(consumer[key]["q01"], np.quantile(data, 0.01, 0), atol=1e-6)
        assert consumer[key]["p99"] == consumer[key]["q99"]
    stats = json.loads((version_dir / "xembody_statistics.json").read_text())
    assert sorted(stats["embodiments"]) == list(ROBOTS)
    assert "mask" not in stats["all"]["action"]
    assert stats["all"]["action"]["commanded_mask"] == [True] * 7
    assert read_xembody_statistics(version_dir / "xembody_statistics.json")["panda"].action.mask
    train = _episodes(loaded, "all", "train")
    for robot in ROBOTS:
        mine = [e for e in train if e["embodiment"] == robot]
        actions = np.concatenate([e["action"] for e in mine])
        entry = stats["embodiments"][robot]
        assert entry["num_trajectories"] == len(mine)
        assert entry["num_transitions"] == len(actions)
        np.testing.assert_allclose(entry["action"]["mean"], actions.mean(0), atol=1e-6)
        np.testing.assert_allclose(entry["action"]["max"], actions.max(0), atol=1e-6)
        assert entry["action"]["p99"] == entry["action"]["q99"]
        assert len(entry["state"]["p01"]) == 8
    assert stats["all"]["num_trajectories"] == len(train)
    card = (version_dir / "DATASET_CARD.md").read_text()
    for section in ("## Motivation", "## Composition", "## Collection process", "## Preprocessing",
                    "## Uses", "## Limitations"):  # fmt: skip
        assert section in card
    assert "| panda | lift |" in card and "0.05, 0.05, 0.05, 0.5, 0.5, 0.5" in card
    assert '- `lift`: "lift"\n' in card
    assert (
        f"Version {XDEMO_VERSION}" in card
        and "No placeholder action" in card
        and "q . q_ref >= 0" in card
        and "| `train[:" in card
    )
    assert "| test_ur5e | `test` | `episode_metadata/embodiment == 'ur5e'` |" in card
    metadata = json.loads((version_dir / "metadata.json").read_text())
    assert metadata["instructions"] == {"lift": ["lift"]}
    assert metadata["q_ref_xyzw"] == [1.0, 0.0, 0.0, 0.0]
    assert metadata["start_modes"] == ["native"]  # the synthetic recordings' default
    assert "pytorch-kinematics" not in json.dumps(metadata)
    assert "xembody.robots.kinematics" in metadata["conventions"]["state"]["source"]
    assert metadata["wrist_camera"]["panda"] is True and metadata["wrist_camera"]["ur5e"] is False


def test_quarantine_report(built: dict[str, Any]) -> None:
    version_dir = built["data"] / "xdemo" / "all" / XDEMO_VERSION
    report = json.loads((version_dir / "quarantine.json").read_text())
    assert report["num_quarantined"] == 3
    reasons = {
        (Path(q["file_path"]).name, q["embodiment"], q["episode_id"]): " ".join(q["reasons"])
        for q in report["episodes"]
    }
    assert "NaN or inf at step 3" in reasons[("session_1.h5", "panda", 1)]
    assert "field 'joint_positions'" in reasons[("session_1.h5", "panda", 1)]
    joint = load_registry()["ur5e"].joint_names[1]
    assert f"joint limits: {joint} = " in reasons[(f"session_{SESSIONS}.h5", "ur5e", 0)]
    assert "cannot open recording" in reasons[(f"session_{SESSIONS}.h5", "panda", None)]
    results = {r.config: r for r in built["summary"].results}
    assert results["all"].num_quarantined == 3 and results["ur5e"].num_quarantined == 1
    # every good session of both robots, less the NaN episode, plus the good one of session 5
    assert results["all"].num_episodes == 2 * SESSIONS * EPISODES - 1 + 1
    assert "quarantined" in built["summary"].table()


@pytest.mark.parametrize(
    "failure", [OSError("disk full (injected)"), KeyboardInterrupt("interrupted (injected)")]
)
def test_failed_or_interrupted_build_keeps_previous_version(
    built: dict[str, Any], raw_dir: Path, monkeypatch: pytest.MonkeyPatch, failure: BaseException
) -> None:
    import tensorflow_datasets as tfds

    from xembody.rlds.build import build

    version_dir = built["data"] / "xdemo" / "ur5e" / XDEMO_VERSION
    before = {p.name: p.read_bytes() for p in version_dir.iterdir()}
    calls = fail_make_example(monkeypatch, failure)
    with pytest.raises(type(failure), match="injected"):
        build(
            raw_dir, data_dir=built["data"], configs=["ur5e"], image_size=IMAGE,
            on_bad_recording="quarantine",
        )  # fmt: skip
    assert calls["n"] == 3
    after = {p.name: p.read_bytes() for p in version_dir.iterdir()}
    assert after == before
    assert not [p for p in built["data"].iterdir() if p.name.startswith(".xdemo-build-")]
    builder = tfds.builder_from_directory(str(version_dir))
    episodes = list(builder.as_dataset(split="train"))
    assert len(episodes) == builder.info.splits["train"].num_examples > 0
    assert {e["episode_metadata"]["embodiment"].numpy() for e in episodes} == {b"ur5e"}


def test_rebuild_replaces_version_and_cli(built: dict[str, Any], raw_dir: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    from xembody.cli import main
    from xembody.rlds.xdemo import _find_image_shape

    data = tmp_path / "tfds"
    assert main(["build", "--raw", str(raw_dir), "--data-dir", str(data), "--configs", "ur5e",
                 "--image-size", "6", "--no-progress", "--on-bad-recording", "quarantine"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "config" in out and "ur5e" in out and "1 episode(s) quarantined" in out
    features = data / "xdemo" / "ur5e" / XDEMO_VERSION / "features.json"
    assert _find_image_shape(json.loads(features.read_text())) == (6, 6)
    assert main(["build", "--raw", str(raw_dir), "--data-dir", str(data), "--configs", "ur5e",
                 "--image-size", "5", "--no-progress", "--on-bad-recording", "quarantine"]) == 0  # fmt: skip
    assert _find_image_shape(json.loads(features.read_text())) == (5, 5)
    assert [p.name for p in (data / "xdemo" / "ur5e").iterdir()] == [XDEMO_VERSION]
    assert main(["build", "--raw", str(raw_dir), "--configs", "pandaa"]) == 2
    assert "unknown config 'pandaa' (did you mean 'panda'?)" in capsys.readouterr().err


def test_configs_come_from_the_registry() -> None:
    from xembody.rlds.xdemo import Xdemo

    registry = load_registry()
    names = [c.name for c in Xdemo.BUILDER_CONFIGS]
    assert names == [*registry, "all"]
    by_name = {c.name: c for c in Xdemo.BUILDER_CONFIGS}
    assert by_name["all"].joint_dim == max(c.dof for c in registry.values())
    assert by_name["ur5e"].joint_dim == 6 and not by_name["ur5e"].pooled
    assert by_name["all"].embodiments == tuple(registry)


def test_configs_follow_the_registry_in_force(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A user registry in force when xdemo is first seen (as in tests/test_bad_inputs.py), then
    the built-ins alone: the configs and the ``all`` build follow the registry of the moment."""
    import tensorflow_datasets as tfds

    from xembody.rlds.build import build
    from xembody.robots.registry import REGISTRY_ENV, registry_to_json

    builtins = load_registry()
    toy = dataclasses.replace(builtins["ur5e"], name="toy_arm")
    user = tmp_path / "user.json"
    user.write_text(registry_to_json({"toy_arm": toy}), encoding="utf-8")
    monkeypatch.setenv(REGISTRY_ENV, str(user))
    from xembody.rlds.xdemo import Xdemo

    assert Xdemo.builder_configs["toy_arm"].embodiments == ("toy_arm",)
    assert Xdemo.builder_configs["all"].embodiments == (*builtins, "toy_arm")
    assert Xdemo.builder_configs["all"] is Xdemo.builder_configs["all"]  # one object per registry
    raw = tmp_path / "raw"
    write_synthetic_recordings(raw, [builtins["ur5e"]], sessions=2, episodes=1, steps=6,
                               image_size=None)  # fmt: skip
    monkeypatch.delenv(REGISTRY_ENV)
    assert "toy_arm" not in Xdemo.builder_configs
    assert Xdemo.builder_configs["all"].embodiments == tuple(builtins)
    tfds.disable_progress_bar()
    summary = build(raw, data_dir=tmp_path / "tfds", configs=["all"])
    assert summary.results[0].num_episodes == 2
    loaded = tfds.builder_from_directory(str(summary.results[0].version_dir))
    assert loaded.info.splits.total_num_examples == 2


def test_beam_without_apache_beam_is_a_clear_error(raw_dir: Path, tmp_path: Path) -> None:
    from xembody.rlds.build import build

    try:
        import apache_beam  # noqa: F401
    except ImportError:
        with pytest.raises(DatasetError, match=r"apache-beam==2\.78\.0"):
            build(
                raw_dir, data_dir=tmp_path, configs=["ur5e"], beam=True,
                on_bad_recording="quarantine",
            )  # fmt: skip
    else:  # pragma: no cover - only where the beam extra is installed
        summary = build(
            raw_dir, data_dir=tmp_path, configs=["ur5e"], beam=True, image_size=4,
            on_bad_recording="quarantine",
        )  # fmt: skip
        assert summary.results[0].num_episodes > 0


def test_bad_arguments(raw_dir: Path, tmp_path: Path) -> None:
    from xembody.rlds.build import build

    with pytest.raises(UnknownEmbodimentError, match="unknown config 'al'"):
        build(raw_dir, data_dir=tmp_path, configs=["al"])
    with pytest.raises(DatasetError, match=r"recording directory .* not found"):
        build(tmp_path / "none", data_dir=tmp_path)
    with pytest.raises(DatasetError, match="--image-size: expected a positive integer"):
        build(raw_dir, data_dir=tmp_path, image_size=0)
    with pytest.raises(DatasetError, match="--on-bad-recording: expected one of error, quarantine"):
        build(raw_dir, data_dir=tmp_path, on_bad_recording="skip")
    # the default policy: the first bad file named, the count of the others, nothing written
    with pytest.raises(
        RecordingError,
        match=rf"session_{SESSIONS}\.h5: cannot open recording .*; 2 more bad episode\(s\) or "
        r"file\(s\); nothing was written \(build with --on-bad-recording quarantine",
    ):
        build(raw_dir, data_dir=tmp_path / "new", configs=["all"])
    assert not (tmp_path / "new").exists()


def test_swap_repairs_a_crash_between_the_two_renames(tmp_path: Path) -> None:
    from xembody.rlds.build import _repair, swap_in

    config_dir = tmp_path / "xdemo" / "panda"
    old, new = config_dir / "1.0.0", tmp_path / "new"
    old.mkdir(parents=True)
    (old / "v").write_text("old")
    new.mkdir()
    (new / "v").write_text("new")
    swap_in(new, old)
    assert (old / "v").read_text() == "new" and not new.exists()
    assert [p.name for p in config_dir.iterdir()] == ["1.0.0"]
    # a crash after the first rename leaves only the aside copy: the next build puts it back
    old.rename(config_dir / ".aside-1.0.0-deadbeef")
    _repair(config_dir, "1.0.0")
    assert (old / "v").read_text() == "new"


def test_step_flag_check() -> None:
    from xembody.rlds.convert import check_flags

    ok = np.array([True, False, False]), np.array([False, False, True]), np.zeros(3, bool)
    assert check_flags(*ok) == []
    assert check_flags(np.array([False, True, False]), ok[1], ok[2]) == [
        "is_first: must be true on the first step only"
    ]
    assert check_flags(ok[0], np.array([True, False, True]), ok[2]) == [
        "is_last: must be true on the last step only"
    ]
    assert check_flags(ok[0], ok[1], np.array([True, False, False])) == [
        "is_terminal: may only be true on the last step"
    ]


def test_camera_roles_by_name() -> None:
    from xembody.rlds.convert import third_person_camera, wrist_camera

    collector = {"image": 0, "wrist_image": 0}
    robosuite = {"robot0_eye_in_hand": 0, "frontview": 0, "agentview": 0}
    assert (third_person_camera(collector), wrist_camera(collector)) == ("image", "wrist_image")
    assert (third_person_camera(robosuite), wrist_camera(robosuite)) == (
        "agentview",
        "robot0_eye_in_hand",
    )
    assert (third_person_camera({"side": 0}), wrist_camera({"side": 0})) == ("side", None)
    assert third_person_camera({}) is None


def test_a_recording_without_a_final_pose_stores_its_executed_steps(tmp_path: Path) -> None:
    """The rule for a source with no pose after its last action (a format 1 recording, an
    ingest): the first T-1 steps, every action executed; is_last / is_terminal on the new last
    step, the dropped step's reward on it, observation T-1 as episode_metadata/final_state."""
    import tensorflow_datasets as tfds

    from xembody.normalize.state import state_from_joints
    from xembody.rlds.build import build

    panda = load_registry()["panda"]
    write_synthetic_recordings(
        tmp_path / "raw", [panda], sessions=2, episodes=1, steps=6, image_size=None, final=False
    )
    build(tmp_path / "raw", data_dir=tmp_path / "tfds", configs=["panda"], progress=False)
    ds = tfds.load("xdemo/panda", data_dir=str(tmp_path / "tfds"), split="all")
    seen = 0
    for ep in tfds.as_numpy(ds):
        meta = ep["episode_metadata"]
        steps = list(ep["steps"])
        native = read_episode(meta["file_path"].decode(), int(meta["episode_id"][-1:]))
        assert not native.has_final_pose and native.num_steps == 6
        assert len(steps) == 5
        assert [bool(s["is_last"]) for s in steps] == [False] * 4 + [True]
        assert [bool(s["is_terminal"]) for s in steps] == [False] * 4 + [bool(meta["terminated"])]
        assert sum(float(s["reward"]) for s in steps) == pytest.approx(native.reward.sum())
        final = state_from_joints(panda, native.joint_positions[-1:], native.gripper_qpos[-1:])
        np.testing.assert_allclose(meta["final_state"], final[0], atol=1e-6)
        assert all(np.abs(s["action"][:6]).max() > 0 for s in steps)  # no placeholder
        seen += 1
    assert seen == 2
