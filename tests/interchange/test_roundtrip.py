"""Ingest -> build -> export LeRobot -> ingest -> build, for a robot registered from a URDF that is
not built in (the Z1), plus the LeRobot v3.0 layout of the export.

The pipeline runs once, in a fresh process (``roundtrip_job.py``: the ``xdemo`` configs are made
from ``$XEMBODY_REGISTRY`` at import time); its numbers come back as JSON."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from xembody.errors import DatasetError
from xembody.interchange import lerobot_format as lr
from xembody.interchange.lerobot_export import export_lerobot

JOB = Path(__file__).with_name("roundtrip_job.py")
ROBOT = "z1arm"


@pytest.fixture(scope="module")
def job(tmp_path_factory: pytest.TempPathFactory, z1_registry: Path) -> tuple[Path, dict[str, Any]]:
    work = tmp_path_factory.mktemp("roundtrip")
    env = dict(os.environ, XEMBODY_REGISTRY=str(z1_registry), TF_CPP_MIN_LOG_LEVEL="2")
    proc = subprocess.run(
        [sys.executable, str(JOB), str(work)], env=env, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    return work, json.loads((work / "result.json").read_text())


def test_export_then_ingest_reproduces_the_dataset(job: tuple[Path, dict[str, Any]]) -> None:
    result = job[1]
    assert result["exports"][ROBOT] == {"cli_status": 0}
    assert result["exports"]["all"] == {"episodes": 6, "frames": 3 * 17 + 3 * 19}
    for name in ("per_robot", "pooled_vs_robot"):
        r = result[name]
        assert r["episodes"] == [6, 6] and r["lengths_equal"], name
        assert r["lengths"] == [17, 17, 17, 19, 19, 19]  # 41 and 46 samples at 50 Hz, name
        # the re-ingested joints are the float32 ones of xdemo 2.0.0: FK moves ~5e-8 m, which the
        # 0.05 m scale makes ~1e-6 in the stored action
        assert r["max_abs"]["state"] <= 1e-6 and r["max_abs"]["action"] <= 5e-6, name
        assert r["max_abs"]["joint_state"] == 0.0 and r["max_abs"]["raw_action"] == 0.0, name
        assert r["images_equal"] and r["splits_equal"], name
        assert r["splits"] == ["test", "train", "val"], name  # sessions kept: splits kept


def test_native_recordings_survive_the_round_trip(job: tuple[Path, dict[str, Any]]) -> None:
    for native in (job[1]["native"], job[1]["native"]["pooled"]):
        assert [a for a, _ in native["files"]] == [b for _, b in native["files"]]
        assert len(native["files"]) == 3
        # xdemo 2.0.0 stores float32: the native float64 values come back rounded once
        assert 0.0 < native["joint_positions"] <= 1e-6
        assert native["raw_action"] <= 1e-6 and native["object_state"] <= 1e-6
        assert native["gripper_qpos"] <= 1e-6  # via the float32 gripper_width of the state
        assert native["flags_equal"]
        wrist = [["agentview", "robot0_eye_in_hand"], ["image", "wrist_image"]]
        assert native["cameras"][:2] == [wrist, wrist]
        assert native["cameras"][2:] == [[["agentview"], ["image"]]] * 4  # zeros not revived


def test_lerobot_v3_layout(job: tuple[Path, dict[str, Any]]) -> None:
    import pyarrow.parquet as pq

    root = job[0] / f"lerobot_{ROBOT}"
    info = json.loads((root / lr.INFO_PATH).read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 20
    assert info["robot_type"] == ROBOT and info["total_episodes"] == 6
    assert info["total_frames"] == 108 and info["total_tasks"] == 1
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert set(info["splits"]) == {"train", "val", "test"}
    features = info["features"]
    assert features["observation.state"]["names"][-1] == "gripper_width"
    # object poses where LeRobot's policies read environment state; no object_state
    assert features["observation.environment_state"]["dtype"] == "float32"
    assert "observation.object_state" not in features
    assert features["is_action_pad"] == {"dtype": "bool", "shape": [1], "names": None}
    assert features["observation.joint_state"]["names"] == [f"joint{i}" for i in range(1, 7)]
    assert features["raw_action"]["shape"] == [5]  # longest native command (3 + session 2)
    assert features["observation.images.image"] == {
        "dtype": "image", "shape": [16, 16, 3], "names": ["height", "width", "channels"]
    }  # fmt: skip
    for key in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        assert features[key]["shape"] == [1]

    data = pq.read_table(root / "data/chunk-000/file-000.parquet")
    assert data.num_rows == info["total_frames"]
    assert data.column_names == list(features)
    assert b"huggingface" in data.schema.metadata
    frame_index = data.column("frame_index").to_numpy()
    timestamp = data.column("timestamp").to_numpy()
    np.testing.assert_allclose(timestamp, frame_index / 20.0, atol=1e-6)
    np.testing.assert_array_equal(data.column("index").to_numpy(), np.arange(data.num_rows))
    cell = data.column("observation.images.image")[0].as_py()
    assert cell["bytes"][:4] == b"\x89PNG"
    assert lr.decode_image(cell["bytes"], "test").shape == (16, 16, 3)

    episodes = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [e["episode_index"] for e in episodes] == list(range(6))
    ends = [e["dataset_to_index"] for e in episodes]
    starts = [e["dataset_from_index"] for e in episodes]
    assert starts == [0, *ends[:-1]] and ends[-1] == info["total_frames"]
    assert all(e["tasks"] == ["pour"] for e in episodes)
    assert {e["xembody/raw_action_dim"] for e in episodes} == {3, 4, 5}
    assert "stats/action/mean" in episodes[0]
    # per-episode image statistics (LeRobot's normalizer needs them after a dataset edit)
    assert np.asarray(episodes[0]["stats/observation.images.image/mean"]).shape == (3, 1, 1)
    assert episodes[0]["stats/observation.images.image/count"] == [episodes[0]["length"]]
    assert not [k for k in episodes[0] if k.startswith(("stats/is_action_pad", "stats/next.done"))]
    pad = data.column("is_action_pad").to_numpy()
    assert pad.sum() == 6 and np.all(pad == data.column("next.done").to_numpy())
    action = lr.column_array(data, "action")
    np.testing.assert_array_equal(action[pad, :6], 0.0)  # the flagged frames: zero motion

    tasks = pq.read_table(root / lr.TASKS_PATH)
    pandas_meta = json.loads(tasks.schema.metadata[b"pandas"])
    assert pandas_meta["index_columns"] == ["task"]
    assert lr.read_tasks(root) == {0: "pour"}

    stats = json.loads((root / lr.STATS_PATH).read_text())
    action = np.concatenate([np.asarray(v) for v in data.column("action").to_pylist()]).reshape(
        -1, 7
    )
    np.testing.assert_allclose(stats["action"]["mean"], action.mean(axis=0), atol=1e-6)
    assert stats["action"]["count"] == [108]
    assert np.asarray(stats["observation.images.image"]["mean"]).shape == (3, 1, 1)
    for key in ("min", "max", "mean", "std", "q01", "q99"):
        assert key in stats["observation.state"]
    assert not [k for k, f in features.items() if f["dtype"] == "bool" and k in stats]
    # raw_action is zero-padded to the longest command; its stats leave the padding out
    raw = lr.column_array(data, "raw_action")
    dims = np.repeat(
        [e["xembody/raw_action_dim"] for e in episodes], [e["length"] for e in episodes]
    )
    np.testing.assert_allclose(stats["raw_action"]["mean"][4], raw[dims > 4, 4].mean(), atol=1e-6)
    assert stats["raw_action"]["mean"][4] != pytest.approx(raw[:, 4].mean())
    xembody = json.loads((root / lr.XEMBODY_META_PATH).read_text())
    assert sorted(i for ids in xembody["splits"].values() for i in ids) == list(range(6))
    assert set(xembody["split_views"]["mini"]) <= set(xembody["splits"]["train"])


def test_pooled_export_pads_joints(job: tuple[Path, dict[str, Any]]) -> None:
    root = job[0] / "lerobot_all"
    info = json.loads((root / lr.INFO_PATH).read_text())
    features = info["features"]
    assert info["robot_type"] == f"mixed:{ROBOT}"
    assert features["observation.joint_state"]["shape"] == [7]  # panda7 is registered
    assert features["observation.joint_state"]["names"] == [f"joint_{i}" for i in range(7)]
    # the mask is not an observation.* key: LeRobot would normalize it as a state input
    assert "observation.joint_state_mask" not in features
    assert features["joint_state_mask"]["dtype"] == "bool"
    data = lr.read_parquet_dir(root, "data")
    mask = lr.column_array(data, "joint_state_mask")
    joints = lr.column_array(data, "observation.joint_state")
    assert mask[:, :6].all() and not mask[:, 6].any()
    assert np.all(joints[:, 6] == 0.0)
    stats = json.loads((root / lr.STATS_PATH).read_text())
    assert "joint_state_mask" not in stats  # no statistics of a bool feature
    # the padded 7th joint: no exported robot has one, so no data (zeros), never a fake spread
    assert stats["observation.joint_state"]["std"][6] == 0.0
    np.testing.assert_allclose(
        stats["observation.joint_state"]["mean"][:6], joints[:, :6].mean(0), atol=1e-6
    )


def test_overwrite_swaps_the_export_in_whole(
    job: tuple[Path, dict[str, Any]], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from xembody.interchange import lerobot_export

    out = tmp_path / "export"
    export_lerobot(f"xdemo/{ROBOT}", out, data_dir=job[0] / "tfds1")
    (out / "marker").write_text("old")
    seen: dict[str, bool] = {}
    real = lerobot_export.replace_directory

    def checked(new: Path, target: Path) -> None:
        seen["old_whole"] = (target / "marker").exists() and (target / lr.INFO_PATH).exists()
        seen["new_whole"] = (new / lr.INFO_PATH).exists() and (new / lr.STATS_PATH).exists()
        real(new, target)

    monkeypatch.setattr(lerobot_export, "replace_directory", checked)
    export_lerobot(f"xdemo/{ROBOT}", out, data_dir=job[0] / "tfds1", overwrite=True)
    assert seen == {"old_whole": True, "new_whole": True}  # no rmtree-then-move window
    assert not (out / "marker").exists() and (out / lr.INFO_PATH).exists()
    assert [p.name for p in tmp_path.iterdir()] == ["export"]  # no temp or aside copy left


def test_export_errors(tmp_path: Path) -> None:
    (tmp_path / "xdemo" / "z1arm" / "1.0.0").mkdir(parents=True)
    for name in ("features.json", "dataset_info.json"):
        (tmp_path / "xdemo" / "z1arm" / "1.0.0" / name).write_text("{}")
    with pytest.raises(DatasetError, match=r"xdemo/z1: no prepared config.*did you mean 'z1arm'"):
        export_lerobot("xdemo/z1", tmp_path / "x", data_dir=tmp_path)
    (tmp_path / "out").mkdir()
    with pytest.raises(DatasetError, match=r"--out: .*out already exists \(pass --overwrite"):
        export_lerobot("xdemo/z1arm", tmp_path / "out", data_dir=tmp_path)


def test_lerobot_reader_errors(tmp_path: Path, z1) -> None:
    from xembody.interchange.ingest import read_source

    with pytest.raises(DatasetError, match=r"not a LeRobot dataset \(meta/info.json not found\)"):
        list(read_source("lerobot", tmp_path, z1))
    lr.write_json(tmp_path / lr.INFO_PATH, {"codebase_version": "v2.1", "fps": 30, "features": {}})
    with pytest.raises(DatasetError, match=r"expected a LeRobot v3 dataset .*found 'v2.1'"):
        list(read_source("lerobot", tmp_path, z1))
