"""The native HDF5 episode format: round trip, atomic writes, and every read problem named."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import h5py
import numpy as np
import pytest

from xembody.collect.recording import (
    Episode,
    EpisodeMeta,
    RecordingWriter,
    executed_episode,
    list_recordings,
    read_episode,
    read_header,
    read_recording,
    recording_path,
)
from xembody.errors import RecordingError
from xembody.rlds.synthetic import synthetic_episode, write_synthetic_recordings
from xembody.robots.config import GripperConfig, RobotConfig, SimulatorSpec

# A 6-DoF arm with a two-joint parallel gripper; the recording format needs no URDF.
ARM = RobotConfig(
    name="arm6",
    urdf="package:xembody/robots/urdf/none.urdf",
    base_link="base",
    ee_link="tool",
    joint_names=tuple(f"j{i}" for i in range(6)),
    joint_limits=((-2.0, 2.0),) * 6,
    gripper=GripperConfig(
        joint_names=("f0", "f1"), qpos_closed=0.0, qpos_open=0.04, width_range=(0.0, 0.08)
    ),
    simulator=SimulatorSpec(robot="UR5e", gripper="Robotiq85Gripper"),
)


def _write(path: Path, episodes: list[Episode]) -> None:
    meta = episodes[0].meta
    with RecordingWriter(path, robot=meta.robot, task=meta.task, session=meta.session) as w:
        for episode in episodes:
            w.append(episode)


def test_round_trip_is_exact(tmp_path: Path) -> None:
    episodes = [synthetic_episode(ARM, session=3, episode_id=i, steps=7 + i) for i in range(3)]
    path = recording_path(tmp_path, "arm6", "lift", 3)
    _write(path, episodes)
    assert path == tmp_path / "arm6" / "lift" / "session_3.h5"
    assert not path.with_name(path.name + ".tmp").exists()
    back = list(read_recording(path))
    assert [e.meta for e in back] == [e.meta for e in episodes]
    for a, b in zip(episodes, back, strict=True):
        for name in ("joint_positions", "gripper_qpos", "raw_action", "common_action", "reward"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert b.joint_positions.dtype == np.float64
        assert set(b.images) == {"agentview", "robot0_eye_in_hand"}
        np.testing.assert_array_equal(a.images["agentview"], b.images["agentview"])
        np.testing.assert_array_equal(a.sim_qpos, b.sim_qpos)
        assert b.sim_model_xml == a.sim_model_xml
        assert b.source == str(path)
        assert b.has_final_pose
        np.testing.assert_array_equal(a.final_joint_positions, b.final_joint_positions)
        np.testing.assert_array_equal(a.final_gripper_qpos, b.final_gripper_qpos)
    header = read_header(path)
    assert (header.robot, header.task, header.session) == ("arm6", "lift", 3)
    assert header.episode_ids == (0, 1, 2)
    assert back[1].meta.key == "arm6/lift/session_3/episode_1"
    assert back[0].num_steps == 7 and back[2].num_steps == 9


def test_images_are_chunked_per_frame_gzip_and_model_xml_stored_once(tmp_path: Path) -> None:
    path = tmp_path / "r.h5"
    _write(path, [synthetic_episode(ARM, episode_id=i, image_size=12) for i in range(2)])
    with h5py.File(path, "r") as f:
        d = f["episode_0/images/agentview"]
        assert d.dtype == np.uint8 and d.chunks == (1, 12, 12, 3) and d.compression == "gzip"
        assert f["episode_0/sim/model_xml"].id == f["episode_1/sim/model_xml"].id  # hard link
        assert list(f["episode_0"].attrs["joint_names"]) == list(ARM.joint_names)
        assert bool(f["episode_0"].attrs["terminated"]) is True


def test_skip_images_and_sim(tmp_path: Path) -> None:
    path = tmp_path / "r.h5"
    _write(path, [synthetic_episode(ARM)])
    episode = read_episode(path, 0, images=False, sim=False)
    assert episode.images == {} and episode.sim_qpos is None and episode.sim_model_xml is None


def test_failed_write_keeps_previous_file(tmp_path: Path) -> None:
    path = tmp_path / "r.h5"
    _write(path, [synthetic_episode(ARM, steps=5)])
    with (
        pytest.raises(RuntimeError, match="collector crashed"),
        RecordingWriter(path, robot="arm6", task="lift", session=0, overwrite=True) as w,
    ):
        w.append(synthetic_episode(ARM, steps=9))
        raise RuntimeError("collector crashed")
    assert [e.num_steps for e in read_recording(path)] == [5]
    assert not path.with_name("r.h5.tmp").exists()
    with pytest.raises(RecordingError, match="already exists"):
        RecordingWriter(path, robot="arm6", task="lift", session=0).open()


def test_writer_rejects_duplicate_and_foreign_episodes(tmp_path: Path) -> None:
    with RecordingWriter(tmp_path / "r.h5", robot="arm6", task="lift", session=0) as w:
        w.append(synthetic_episode(ARM))
        with pytest.raises(RecordingError, match="field 'episode_id': duplicate id 0"):
            w.append(synthetic_episode(ARM))
        with pytest.raises(RecordingError, match=r"this file holds \('arm6', 'lift', 0\)"):
            w.append(synthetic_episode(ARM, session=1, episode_id=1))


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"joint_positions": np.zeros((0, 6))}, "field 'joint_positions': episode has zero steps"),
        ({"gripper_qpos": np.zeros((4, 2))}, r"field 'gripper_qpos': expected shape \(6, 2\)"),
        ({"joint_velocities": np.zeros((6, 5))}, r"'joint_velocities': expected shape \(6, 6\)"),
        ({"timestamps": np.zeros(6)}, "field 'timestamps': expected strictly increasing"),
        ({"common_action": np.zeros((6, 6))}, r"'common_action': expected shape \(6, 7\)"),
        ({"reward": np.zeros((6, 1))}, r"field 'reward': expected shape \(T,\)"),
        ({"images": {"cam": np.zeros((6, 4, 4, 3))}}, "'images/cam': expected uint8 pixels"),
        ({"images": {"cam": np.zeros((6, 4, 4), np.uint8)}}, r"expected shape \(T, H, W, 3\)"),
    ],
)
def test_episode_validation(change: dict[str, object], match: str) -> None:
    episode = synthetic_episode(ARM, steps=6)
    with pytest.raises(RecordingError, match=match):
        dataclasses.replace(episode, **change)  # type: ignore[arg-type]


def test_episode_meta_validation() -> None:
    with pytest.raises(RecordingError, match=r"EpisodeMeta\.robot: expected a non-empty name"):
        EpisodeMeta("a/b", "lift", 0, 0, ("j",), 20.0)
    with pytest.raises(RecordingError, match=r"EpisodeMeta\.session: expected an integer >= 0"):
        EpisodeMeta("arm", "lift", -1, 0, ("j",), 20.0)
    with pytest.raises(RecordingError, match=r"EpisodeMeta\.control_hz: expected a positive"):
        EpisodeMeta("arm", "lift", 0, 0, ("j",), 0.0)


@pytest.fixture()
def good_file(tmp_path: Path) -> Path:
    path = tmp_path / "arm6" / "lift" / "session_0.h5"
    _write(path, [synthetic_episode(ARM, episode_id=i, steps=6) for i in range(2)])
    return path


def test_nan_joint_names_file_episode_field_and_step(good_file: Path) -> None:
    with h5py.File(good_file, "r+") as f:
        f["episode_1/joint_positions"][3, 2] = np.nan
    assert read_episode(good_file, 0).num_steps == 6  # the other episode still reads
    with pytest.raises(
        RecordingError,
        match=rf"^{good_file}, episode_1, field 'joint_positions': .*NaN or inf at step 3",
    ):
        list(read_recording(good_file))


def test_missing_key_and_attribute(good_file: Path) -> None:
    with h5py.File(good_file, "r+") as f:
        del f["episode_0/raw_action"]
        del f["episode_1"].attrs["success"]
    with pytest.raises(RecordingError, match=r"episode_0, field 'raw_action': missing"):
        read_episode(good_file, 0)
    with pytest.raises(RecordingError, match=r"episode_1, attribute 'success': missing"):
        read_episode(good_file, 1)
    with pytest.raises(RecordingError, match="episode_7: no such episode"):
        read_episode(good_file, 7)


def test_wrong_shape_on_disk(good_file: Path) -> None:
    with h5py.File(good_file, "r+") as f:
        del f["episode_0/common_action"]
        f["episode_0/common_action"] = np.zeros((5, 7))
    with pytest.raises(
        RecordingError, match=r"episode_0, field 'common_action': expected shape \(6, 7\)"
    ):
        read_episode(good_file, 0)


def test_truncated_and_foreign_files(good_file: Path, tmp_path: Path) -> None:
    data = good_file.read_bytes()
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(data[: len(data) // 3])
    with pytest.raises(RecordingError, match=r"truncated\.h5: cannot open recording"):
        list(read_recording(truncated))
    text = tmp_path / "text.h5"
    text.write_text("not hdf5")
    with pytest.raises(RecordingError, match="not an HDF5 file"):
        read_header(text)
    with pytest.raises(RecordingError, match="recording not found"):
        read_header(tmp_path / "absent.h5")
    with h5py.File(tmp_path / "stray.h5", "w") as f:
        f.attrs.update({"robot": "arm6", "task": "lift", "session": 0})
        f.create_group("notes")
    with pytest.raises(RecordingError, match="group 'notes': unexpected top-level entry"):
        read_header(tmp_path / "stray.h5")


def test_list_recordings_sorted(tmp_path: Path) -> None:
    other = dataclasses.replace(ARM, name="arm7b")
    write_synthetic_recordings(
        tmp_path, [other, ARM], tasks=("stack", "lift"), sessions=3, episodes=1, steps=3
    )
    (tmp_path / "arm6" / "lift" / "notes.txt").write_text("ignored")
    found = [p.relative_to(tmp_path).as_posix() for p in list_recordings(tmp_path)]
    assert found[:3] == [
        "arm6/lift/session_0.h5",
        "arm6/lift/session_1.h5",
        "arm6/lift/session_2.h5",
    ]
    assert len(found) == 12 and found[-1] == "arm7b/stack/session_2.h5"
    with pytest.raises(RecordingError, match="raw recording directory not found"):
        list_recordings(tmp_path / "nope")


def test_without_a_final_pose_the_last_observation_becomes_it(tmp_path: Path) -> None:
    """The rule for a recording without ``final/`` (format 1, an ingested source): its first
    ``T - 1`` steps, observation ``T - 1`` as the pose the last stored action reached, the
    dropped step's reward added to the last stored one; with ``final/`` nothing changes."""
    full = synthetic_episode(ARM, steps=9, success=True)
    bare = dataclasses.replace(full, final_joint_positions=None, final_gripper_qpos=None)
    path = recording_path(tmp_path, "arm6", "lift", 0)
    _write(path, [bare])
    back = read_episode(path, 0)
    assert not back.has_final_pose
    with h5py.File(path) as f:
        assert "final" not in f["episode_0"]
    stored = executed_episode(back)
    assert stored.num_steps == 8 and stored.has_final_pose
    np.testing.assert_array_equal(stored.joint_positions, full.joint_positions[:-1])
    np.testing.assert_array_equal(stored.final_joint_positions, full.joint_positions[-1])
    np.testing.assert_array_equal(stored.final_gripper_qpos, full.gripper_qpos[-1])
    assert stored.images["agentview"].shape[0] == 8 and stored.sim_qpos.shape[0] == 8
    assert stored.reward.sum() == pytest.approx(full.reward.sum()) and full.reward[-1] > 0
    assert stored.meta == back.meta  # how it ended stays (success, terminated)
    assert executed_episode(full) is full
    one = dataclasses.replace(
        synthetic_episode(ARM, steps=1), final_joint_positions=None, final_gripper_qpos=None
    )
    with pytest.raises(RecordingError, match=r"final/joint_positions.*one-step episode"):
        executed_episode(one)


def test_a_final_pose_needs_both_parts_and_the_right_width() -> None:
    full = synthetic_episode(ARM, steps=4)
    with pytest.raises(RecordingError, match=r"final/gripper_qpos.*missing"):
        dataclasses.replace(full, final_gripper_qpos=None)
    with pytest.raises(RecordingError, match=r"final/joint_positions.*expected shape \(1, 6\)"):
        dataclasses.replace(full, final_joint_positions=np.zeros(5))
