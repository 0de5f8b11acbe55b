"""``xembody ingest``: each source format -> native recordings of a user-registered robot (Z1).

No TensorFlow here: the native files are checked directly and against the builder's own numeric
conversion (``xembody.rlds.convert.convert_numeric``)."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from xembody.cli import main
from xembody.collect.recording import read_recording
from xembody.errors import ConfigError, RecordingError
from xembody.interchange.ingest import ingest, read_source
from xembody.normalize.gripper import qpos_to_width
from xembody.robots.config import RobotConfig

ROBOT = "z1arm"


def joint_wave(config: RobotConfig, t: np.ndarray, seed: int) -> np.ndarray:
    """A smooth joint trajectory ``(T, dof)`` inside the middle half of every joint range."""
    rng = np.random.default_rng(seed)
    lim = np.asarray(config.joint_limits)
    mid, half = lim.mean(axis=1), (lim[:, 1] - lim[:, 0]) / 4
    freq, phase = rng.uniform(0.1, 0.4, config.dof), rng.uniform(0, 2 * np.pi, config.dof)
    return mid + half * np.sin(2 * np.pi * freq * t[:, None] + phase)


def gripper_wave(t: np.ndarray) -> np.ndarray:
    """jointGripper: open (-1.5 rad) for the first half, closed (0) after."""
    return np.where(t < t[-1] / 2, -1.5, 0.0)


def frames(steps: int, seed: int) -> np.ndarray:
    """Frames whose pixel [0, 0, 0] is the frame number (to trace holds and flips)."""
    out = np.random.default_rng(seed).integers(0, 255, (steps, 6, 8, 3), dtype=np.uint8)
    out[:, 0, 0, 0] = np.arange(steps) % 256
    return out


@pytest.fixture(scope="module")
def plain_hdf5(tmp_path_factory: pytest.TempPathFactory, z1: RobotConfig) -> Path:
    """Two 50 Hz episodes, joints in reverse order plus the gripper joint and an unknown column."""
    path = tmp_path_factory.mktemp("plain") / "demos.h5"
    names = [*z1.joint_names[::-1], "jointGripper", "conveyor"]
    with h5py.File(path, "w") as f:
        f.attrs["task"] = "pour"
        for k, steps in enumerate((51, 46)):
            t = np.arange(steps) / 50.0
            q = joint_wave(z1, t, k)
            cols = np.concatenate([q[:, ::-1], gripper_wave(t)[:, None], np.ones((steps, 1))], 1)
            g = f.create_group(f"episode_{k}")
            g["joint_positions"] = cols
            g["joint_names"] = np.array(names, dtype=h5py.string_dtype())
            g["timestamps"] = t + 3.0  # absolute times: native ones start at 0
            g["reward"] = (np.arange(steps) == steps - 1).astype(float)
            g["images/agentview"] = frames(steps, k)
            g.attrs["instruction"] = "pour the water"
    return path


@pytest.fixture(scope="module")
def ingested_hdf5(plain_hdf5: Path, z1_registry: Path, tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("raw")
    summary = ingest(ROBOT, "hdf5", plain_hdf5, out, registry=z1_registry)
    return summary, list(read_recording(out / ROBOT / "pour" / "session_0.h5"))


def test_hdf5_resampled_by_name(ingested_hdf5, plain_hdf5: Path, z1: RobotConfig) -> None:
    summary, episodes = ingested_hdf5
    assert summary.num_episodes == 2 and summary.resampled == 2
    with h5py.File(plain_hdf5, "r") as f:
        for episode, k in zip(episodes, (0, 1), strict=True):
            src_t = f[f"episode_{k}/timestamps"][()] - 3.0
            src = f[f"episode_{k}/joint_positions"][()]
            steps = int(np.floor(src_t[-1] * 20 + 1e-9)) + 1  # 50 Hz -> 20 Hz
            assert episode.num_steps == steps
            np.testing.assert_allclose(episode.timestamps, np.arange(steps) / 20.0, atol=1e-12)
            # registry joint j is source column dof-1-j, linearly interpolated at k / 20 s
            for j in range(z1.dof):
                expected = np.interp(episode.timestamps, src_t, src[:, z1.dof - 1 - j])
                np.testing.assert_allclose(episode.joint_positions[:, j], expected, atol=1e-9)
            # gripper: the jointGripper column, held (zero-order) at the new times
            held = np.searchsorted(src_t, episode.timestamps + 1e-9, side="right") - 1
            np.testing.assert_array_equal(episode.gripper_qpos[:, 0], src[held, z1.dof])
            pixels = f[f"episode_{k}/images/agentview"][()]
            np.testing.assert_array_equal(episode.images["agentview"], pixels[held])
            assert episode.meta.instruction == "pour the water"
            assert episode.meta.control_hz == z1.control_hz
            assert episode.meta.joint_names == z1.joint_names


def test_common_action_is_what_the_builder_computes(ingested_hdf5, z1: RobotConfig) -> None:
    from xembody.rlds.convert import check_episode, convert_numeric

    for episode in ingested_hdf5[1]:
        assert check_episode(z1, episode) == []
        built = convert_numeric(z1, episode)
        # no pose after the last action: the build stores the first T-1 steps, each executed
        assert not episode.has_final_pose and built.action.shape[0] == episode.num_steps - 1
        np.testing.assert_allclose(episode.common_action[:-1], built.action, atol=1e-6)
        # without a commanded opening the gripper target is the opening reached one step later
        width = qpos_to_width(z1.gripper, episode.gripper_qpos)
        opening = width / z1.gripper.width_range[1]
        np.testing.assert_allclose(episode.common_action[:-1, 6], opening[1:], atol=1e-12)
        # raw_action: the joint targets q[t+1] and the commanded opening
        np.testing.assert_array_equal(
            episode.raw_action[:-1, : z1.dof], episode.joint_positions[1:]
        )
        np.testing.assert_array_equal(episode.raw_action[:, z1.dof], episode.common_action[:, 6])
        assert episode.meta.success and episode.meta.terminated  # a reward on the last step


def test_npz_on_grid_is_exact(tmp_path: Path, z1_registry: Path, z1: RobotConfig) -> None:
    t = np.arange(30) / 20.0
    q = joint_wave(z1, t, 5)
    width = np.where(t < 0.7, 0.08, 0.01)
    actions = np.random.default_rng(1).normal(size=(30, 4))
    np.savez(
        tmp_path / "ep.npz",
        joint_positions=q,
        joint_names=np.array(z1.joint_names),
        fps=np.array(20.0),
        gripper_width=width,
        gripper_command=(t < 0.6).astype(float),
        actions=actions,
        success=np.array(False),
        **{"images/robot0_eye_in_hand": frames(30, 2)},
    )
    out = tmp_path / "raw"
    summary = ingest(ROBOT, "npz", tmp_path / "ep.npz", out, task="wipe", registry=z1_registry)
    assert summary.resampled == 0
    (episode,) = read_recording(out / ROBOT / "wipe" / "session_0.h5")
    np.testing.assert_array_equal(episode.joint_positions, q)
    np.testing.assert_allclose(qpos_to_width(z1.gripper, episode.gripper_qpos), width, atol=1e-12)
    np.testing.assert_array_equal(episode.raw_action, actions)
    np.testing.assert_array_equal(episode.common_action[:, 6], (t < 0.6).astype(float))
    np.testing.assert_allclose(episode.joint_velocities, np.gradient(q, t, axis=0))
    assert not episode.meta.success and not episode.meta.terminated
    assert list(episode.images) == ["robot0_eye_in_hand"]
    # a second ingest of the same task goes to the next free session
    ingest(ROBOT, "npz", tmp_path / "ep.npz", out, task="wipe", registry=z1_registry)
    assert (out / ROBOT / "wipe" / "session_1.h5").is_file()


def test_robomimic(tmp_path: Path, z1_registry: Path, z1: RobotConfig) -> None:
    path = tmp_path / "image.hdf5"
    steps = 25
    t = np.arange(steps) / 20.0
    q = joint_wave(z1, t, 9)
    fingers = np.stack([gripper_wave(t), -gripper_wave(t)], axis=1)  # (T, 2) robosuite-style
    actions = np.concatenate([np.zeros((steps, 6)), np.where(t < 0.5, -1.0, 1.0)[:, None]], 1)
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["env_args"] = json.dumps(
            {"env_name": "Lift", "env_kwargs": {"control_freq": 20}}
        )
        for n in (10, 2):  # read in demo-number order
            demo = data.create_group(f"demo_{n}")
            demo["obs/robot0_joint_pos"] = q + 0.01 * n
            demo["obs/robot0_gripper_qpos"] = fingers
            demo["obs/agentview_image"] = frames(steps, n)
            demo["obs/object"] = np.ones((steps, 10))
            demo["actions"] = actions
            demo["rewards"] = np.zeros(steps)
    out = tmp_path / "raw"
    ingest(ROBOT, "robomimic", path, out, task="Lift", registry=z1_registry)
    episodes = list(read_recording(out / ROBOT / "Lift" / "session_0.h5"))
    assert len(episodes) == 2
    ep2 = episodes[0]
    assert ep2.meta.episode_id == 0 and ep2.meta.instruction == "pick up the red cube"
    np.testing.assert_array_equal(ep2.joint_positions, q + 0.02)
    np.testing.assert_array_equal(episodes[1].joint_positions, q + 0.1)
    np.testing.assert_array_equal(ep2.gripper_qpos[:, 0], fingers[:, 0])  # first finger column
    np.testing.assert_array_equal(ep2.raw_action, actions)
    np.testing.assert_array_equal(ep2.common_action[:, 6], np.where(t < 0.5, 1.0, 0.0))
    np.testing.assert_array_equal(ep2.images["agentview"], frames(steps, 2)[:, ::-1])  # upright
    assert ep2.object_state.shape == (steps, 10)


def test_missing_joint_names_what_is_there(tmp_path: Path, z1_registry: Path, z1) -> None:
    t = np.arange(5) / 20.0
    q = joint_wave(z1, t, 0)
    names = ["joint1", "joint2", "joint3", "joint4", "elbow", "joint6"]
    np.savez(tmp_path / "ep.npz", joint_positions=q, joint_names=np.array(names), fps=20.0)
    with pytest.raises(RecordingError, match=r"joints \['joint5'\] of the robot are not in the "
                       r"recording; the recording has \['joint1', .*'elbow', 'joint6'\]"):  # fmt: skip
        ingest(ROBOT, "npz", tmp_path / "ep.npz", tmp_path / "raw", task="x", registry=z1_registry)
    assert not (tmp_path / "raw" / ROBOT / "x" / "session_0.h5").exists()


def test_errors_leave_nothing_behind(tmp_path: Path, z1_registry: Path, z1) -> None:
    src = tmp_path / "src"
    src.mkdir()
    t = np.arange(6) / 20.0
    grip = {"gripper_width": np.full(6, 0.05)}
    np.savez(src / "a.npz", joint_positions=joint_wave(z1, t, 0), fps=20.0, **grip)
    np.savez(src / "b.npz", joint_positions=joint_wave(z1, t, 1), **grip)  # no rate
    out = tmp_path / "raw"
    with pytest.raises(
        RecordingError, match=r"b\.npz: the recording has no timestamps and no rate"
    ):
        ingest(ROBOT, "npz", src, out, task="push", registry=z1_registry)
    assert not any(out.rglob("*.h5*"))
    summary = ingest(ROBOT, "npz", src, out, task="push", fps=20.0, session=4, registry=z1_registry)
    assert [p.name for p, _, _ in summary.files] == ["session_4.h5"]
    assert summary.num_episodes == 2
    with pytest.raises(RecordingError, match=r"session_4\.h5: recording already exists"):
        ingest(ROBOT, "npz", src, out, task="push", fps=20.0, session=4, registry=z1_registry)
    np.savez(src / "c.npz", joint_positions=joint_wave(z1, t, 2), fps=20.0)  # no gripper
    with pytest.raises(RecordingError, match=r"c\.npz, field 'gripper': robot 'z1arm' has gripper"):
        ingest(ROBOT, "npz", src / "c.npz", out, task="push", registry=z1_registry)
    with pytest.raises(ConfigError, match=r"--format: expected one of .*found 'npy'.*did you mean"):
        list(read_source("npy", src, z1))
    with pytest.raises(ConfigError, match=r"--task: expected a name"):
        ingest(ROBOT, "npz", src, out, task="a/b", registry=z1_registry)
    with pytest.raises(RecordingError, match=r"a\.npz, field 'joint_positions': 3 unnamed columns"):
        np.savez(src / "a.npz", joint_positions=np.zeros((6, 3)), fps=20.0, **grip)
        ingest(ROBOT, "npz", src / "a.npz", out, task="push", registry=z1_registry)


def test_cli(tmp_path: Path, z1_registry: Path, z1, capsys: pytest.CaptureFixture[str]) -> None:
    t = np.arange(8) / 20.0
    np.savez(tmp_path / "ep.npz", joint_positions=joint_wave(z1, t, 3),
             joint_names=np.array(z1.joint_names), gripper_width=np.full(8, 0.02))  # fmt: skip
    args = ["ingest", "--robot", ROBOT, "--format", "npz", "--input", str(tmp_path / "ep.npz"),
            "--raw", str(tmp_path / "raw"), "--task", "poke", "--registry", str(z1_registry)]  # fmt: skip
    assert main([*args, "--fps", "40"]) == 0
    captured = capsys.readouterr()
    assert "ingested 1 episodes (4 steps) of 'z1arm', 1 resampled" in captured.out
    progress = [line.split(" ep")[0] for line in captured.err.splitlines()]  # not a terminal
    assert progress == ["ingest: checking: 1", "ingest: writing: 100% (1/1"], captured.err
    assert main([*args, "--fps", "40", "--session", "1", "--no-progress"]) == 0
    assert capsys.readouterr().err == ""
    assert main([*args, "--session", "0"]) == 2
    assert "error: " in capsys.readouterr().err
    # a bad value met in library code (ConfigError) is still one error line and exit 2
    assert main([*args, "--fps", "0"]) == 2
    err = capsys.readouterr().err
    assert err == "error: --fps: expected a positive number of Hz, found 0.0\n", err
    assert main([*args[:2], "nosuchbot", *args[3:], "--fps", "20"]) == 2
    assert "unknown embodiment 'nosuchbot'" in capsys.readouterr().err
