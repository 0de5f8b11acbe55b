"""Ingest -> build -> export LeRobot -> ingest -> build, for a robot registered from a URDF that is
not built in (the Z1), plus the LeRobot v3.0 layout of the export.

The pipeline runs once, in a fresh process (``roundtrip_job.py``: the ``xdemo`` configs are made
from ``$XEMBODY_REGISTRY`` at import time); its numbers come back as JSON."""

from __future__ import annotations

import json
import os
import shutil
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
    # one frame per action: each episode's terminal step is not a frame
    assert result["exports"]["all"] == {"episodes": 6, "frames": 3 * 16 + 3 * 18}
    for name in ("per_robot", "pooled_vs_robot"):
        r = result[name]
        assert r["episodes"] == [6, 6] and r["lengths_equal"], name
        # 41 and 46 samples at 50 Hz: 17 and 19 steps, of which the ingest (no pose after the
        # last action) stores 16 and 18; the round trip keeps the final pose
        assert r["lengths"] == [16, 16, 16, 18, 18, 18], name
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
        assert native["reward"] == 0.0  # the dropped step's reward, on the last stored one
        assert native["final_joint_positions"] <= 1e-6 and native["final_gripper_qpos"] <= 1e-6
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
    assert info["total_frames"] == 102 and info["total_tasks"] == 1  # every stored step a frame
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert set(info["splits"]) == {"train", "val", "test"}
    features = info["features"]
    assert features["observation.state"]["names"][-1] == "gripper_width"
    # object poses where LeRobot's policies read environment state; no object_state
    assert features["observation.environment_state"]["dtype"] == "float32"
    assert "observation.object_state" not in features
    assert "is_action_pad" not in features  # no frame holds the zero-motion placeholder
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
    assert not [k for k in episodes[0] if k.startswith("stats/next.done")]
    lengths = [e["length"] for e in episodes]
    assert sorted(lengths) == [16, 16, 16, 18, 18, 18]  # the stored steps, one frame per action
    done = data.column("next.done").to_numpy()
    np.testing.assert_array_equal(np.flatnonzero(done), np.asarray(ends) - 1)
    action = lr.column_array(data, "action")
    assert not np.all(action[:, :6] == 0.0, axis=1).any()  # no zero-motion placeholder target
    # the recordings' reward is k on the terminal step (k = 1: the 19-step episodes): it lands
    # on the last frame
    reward = lr.column_array(data, "next.reward")
    np.testing.assert_array_equal(reward[done], np.asarray(lengths) == 18)
    assert not reward[~done].any()

    assert not (root / lr.TERMINAL_PATH).exists()
    assert all(len(e[lr.FINAL_STATE]) == 8 and len(e[lr.FINAL_JOINT_STATE]) == 6 for e in episodes)
    xmeta = json.loads((root / lr.XEMBODY_META_PATH).read_text())
    assert xmeta["export_format"] == lr.EXPORT_FORMAT == 3 and "terminal_steps" not in xmeta
    assert xmeta["split"] == "all"

    tasks = pq.read_table(root / lr.TASKS_PATH)
    pandas_meta = json.loads(tasks.schema.metadata[b"pandas"])
    assert pandas_meta["index_columns"] == ["task"]
    assert lr.read_tasks(root) == {0: "pour"}

    stats = json.loads((root / lr.STATS_PATH).read_text())
    action = np.concatenate([np.asarray(v) for v in data.column("action").to_pylist()]).reshape(
        -1, 7
    )
    np.testing.assert_allclose(stats["action"]["mean"], action.mean(axis=0), atol=1e-6)
    assert stats["action"]["count"] == [102]  # every frame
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


def _as_format_1(new: Path, old: Path) -> None:
    """``new`` as xembody exported it before the terminal sidecar (format 1): every step a frame,
    the last one flagged ``is_action_pad``, no ``export_format`` in ``meta/xembody.json``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    shutil.copytree(new, old)
    meta = json.loads((new / lr.XEMBODY_META_PATH).read_text())
    episodes_path = old / lr.EPISODES_PATH.format(chunk_index=0, file_index=0)
    episodes = pq.read_table(episodes_path).to_pylist()
    steps, restored = lr.restore_terminal_steps(
        new, lr.read_parquet_dir(new, "data"), episodes, meta
    )
    assert restored
    steps = steps.sort_by([("episode_index", "ascending"), ("frame_index", "ascending")])
    steps = steps.append_column("index", pa.array(np.arange(steps.num_rows)))
    steps = steps.append_column("is_action_pad", steps.column("next.done"))
    (old / lr.TERMINAL_PATH).unlink()
    for path in (old / "data").glob("chunk-*/file-*.parquet"):
        path.unlink()
    pq.write_table(steps, old / lr.DATA_PATH.format(chunk_index=0, file_index=0))
    first = 0
    for e in episodes:
        e["length"] += 1
        e["dataset_from_index"], e["dataset_to_index"] = first, first + e["length"]
        first += e["length"]
    pq.write_table(pa.Table.from_pylist(episodes), episodes_path)
    del meta["export_format"], meta["terminal_steps"]
    lr.write_json(old / lr.XEMBODY_META_PATH, meta)
    info = json.loads((old / lr.INFO_PATH).read_text())
    info["total_frames"] = steps.num_rows
    info["features"]["is_action_pad"] = {"dtype": "bool", "shape": [1], "names": None}
    lr.write_json(old / lr.INFO_PATH, info)


def _episodes_of(root: Path, z1: Any) -> list[Any]:
    from xembody.interchange.ingest import read_source

    return list(read_source("lerobot", root, z1))


def test_format_2_exports_keep_the_terminal_step_in_the_sidecar(
    job: tuple[Path, dict[str, Any]], z1: Any
) -> None:
    """The export of a build older than xdemo 3.0.0 (no final pose): frames 0..T-2 in data/,
    step T-1 in the sidecar, the last frame's reward plus the terminal step's; ingest puts the
    terminal step back."""
    import pyarrow.parquet as pq

    root = job[0] / f"lerobot_{ROBOT}_format2"
    xmeta = json.loads((root / lr.XEMBODY_META_PATH).read_text())
    assert xmeta["export_format"] == 2 and xmeta["terminal_steps"] == lr.TERMINAL_PATH
    info = json.loads((root / lr.INFO_PATH).read_text())
    assert info["total_frames"] == 96  # 102 steps - 6 terminal
    episodes = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    lengths = [e["length"] for e in episodes]
    assert sorted(lengths) == [15, 15, 15, 17, 17, 17]
    side = pq.read_table(root / lr.TERMINAL_PATH)
    assert side.num_rows == 6 and b"huggingface" in side.schema.metadata
    assert side.column_names == [
        *(k for k in info["features"] if k != "index"),
        lr.LAST_FRAME_REWARD,
    ]
    assert side.column("frame_index").to_pylist() == lengths
    assert side.column("episode_index").to_pylist() == list(range(6))
    np.testing.assert_allclose(
        lr.column_array(side, "timestamp"), np.asarray(lengths) / 20.0, atol=1e-6
    )
    assert lr.column_array(side, lr.LAST_FRAME_REWARD).tolist() == [0.0] * 6
    assert lr.decode_image(side.column("observation.images.image")[0].as_py()["bytes"], "t").shape
    assert sorted(e.joint_positions.shape[0] for e in _episodes_of(root, z1)) == [16] * 3 + [18] * 3


def test_format_1_exports_still_ingest(
    job: tuple[Path, dict[str, Any]], tmp_path: Path, z1: Any
) -> None:
    """An export from before the terminal sidecar reads as the same episodes as a format 2 one."""
    new = job[0] / f"lerobot_{ROBOT}_format2"
    _as_format_1(new, tmp_path / "old")
    now, before = _episodes_of(new, z1), _episodes_of(tmp_path / "old", z1)
    assert len(now) == len(before) == 6
    for a, b in zip(now, before, strict=True):
        assert a.joint_positions.shape[0] in (16, 18)  # the steps of the xdemo episode
        for name in ("joint_positions", "timestamps", "gripper_width", "gripper_command",
                     "actions", "reward", "object_state"):  # fmt: skip
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        assert sorted(a.images) == sorted(b.images)
        for camera in a.images:
            np.testing.assert_array_equal(a.images[camera], b.images[camera])
        assert (a.success, a.terminated, a.instruction) == (b.success, b.terminated, b.instruction)


def test_terminal_sidecar_errors(job: tuple[Path, dict[str, Any]], tmp_path: Path, z1) -> None:
    """A sidecar that does not match the episodes table is refused, naming file and field."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    bad = tmp_path / "bad"
    shutil.copytree(job[0] / f"lerobot_{ROBOT}_format2", bad)
    side = pq.read_table(bad / lr.TERMINAL_PATH)
    pq.write_table(side.slice(0, 5), bad / lr.TERMINAL_PATH)
    with pytest.raises(
        DatasetError,
        match=r"xembody_terminal.parquet, field 'episode_index': 5 terminal steps for 6 episodes",
    ):
        _episodes_of(bad, z1)
    frame = side.column("frame_index").to_numpy() + 1
    position = side.schema.get_field_index("frame_index")
    column = side.schema.field(position)
    pq.write_table(side.set_column(position, column, pa.array(frame)), bad / lr.TERMINAL_PATH)
    with pytest.raises(DatasetError, match=r"xembody_terminal.parquet, field 'frame_index'"):
        _episodes_of(bad, z1)
    (bad / lr.TERMINAL_PATH).unlink()
    with pytest.raises(
        DatasetError,
        match=r"xembody.json, field 'export_format': format 2 keeps .* which is missing",
    ):
        _episodes_of(bad, z1)
    meta = json.loads((bad / lr.XEMBODY_META_PATH).read_text())
    lr.write_json(bad / lr.XEMBODY_META_PATH, {**meta, "export_format": 4})
    with pytest.raises(DatasetError, match=r"field 'export_format': expected an integer 1..3"):
        _episodes_of(bad, z1)
