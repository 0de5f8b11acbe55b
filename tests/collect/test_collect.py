"""Collecting real robosuite episodes: files, manifest, resume, determinism, replay."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from xembody.collect.collector import CollectConfig, collect
from xembody.collect.manifest import Manifest
from xembody.collect.recording import list_recordings, read_recording
from xembody.collect.replay import replay
from xembody.collect.worker import PARTS_DIR, WorkerOptions

OPTIONS = WorkerOptions(image_size=32, cameras=("image",), failure_fraction=0.0)


def _config(out: Path, robots: tuple[str, ...] = ("panda", "ur5e")) -> CollectConfig:
    """Lift, two episodes in two sessions per robot, one worker, seed 3."""
    return CollectConfig(
        tasks=("Lift",), robots=robots, episodes=2, sessions=2, workers=1, out=str(out),
        options=OPTIONS, seed=3,
    )  # fmt: skip


@pytest.fixture(scope="module")
def raw(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("raw")
    summary = collect(_config(out), progress=False)
    assert summary.recorded == 4 and summary.skipped == 0
    return out


def test_files_manifest_and_contents(raw: Path) -> None:
    files = list_recordings(raw)
    assert [f.relative_to(raw).as_posix() for f in files] == [
        "panda/Lift/session_0.h5", "panda/Lift/session_1.h5",
        "ur5e/Lift/session_0.h5", "ur5e/Lift/session_1.h5",
    ]  # fmt: skip
    assert not (raw / PARTS_DIR).exists() or not any((raw / PARTS_DIR).rglob("*.h5"))
    assert len(Manifest.load(raw).records) == 4
    episode = next(read_recording(files[0]))
    T = episode.num_steps
    assert episode.joint_positions.shape == (T, 7)
    assert episode.images["image"].shape == (T, 32, 32, 3)
    assert episode.common_action.shape == (T, 7)
    assert np.all(episode.common_action[:, 6] >= 0) and np.all(episode.common_action[:, 6] <= 1)
    assert episode.meta.success  # no failure injection: the expert lifts the cube
    assert episode.meta.terminated
    # the pose the last action reached (replay checks it is: test_replay_reproduces_...)
    assert episode.has_final_pose and episode.final_joint_positions is not None
    assert episode.final_joint_positions.shape == (7,)
    assert np.abs(episode.final_joint_positions - episode.joint_positions[-1]).max() > 0


def test_rerun_skips_everything(raw: Path) -> None:
    summary = collect(_config(raw), progress=False)
    assert summary.recorded == 0 and summary.skipped == 4


def test_same_seed_same_episode_regardless_of_order(raw: Path, tmp_path: Path) -> None:
    # Collect only ur5e (so the worker's env history differs) and compare with the module run.
    collect(_config(tmp_path, robots=("ur5e",)), progress=False)
    a = next(read_recording(raw / "ur5e/Lift/session_1.h5", images=False))
    b = next(read_recording(tmp_path / "ur5e/Lift/session_1.h5", images=False))
    np.testing.assert_array_equal(a.joint_positions, b.joint_positions)
    np.testing.assert_array_equal(a.common_action, b.common_action)


def test_replay_reproduces_joint_trajectory(raw: Path) -> None:
    # two robots collected in one process: each file must carry its own scene (robosuite's
    # get_xml returns the model parsed last) and replay exactly from its seed; the action replay
    # runs every action, the last one to the recorded final pose
    for name in ("panda/Lift/session_0.h5", "panda/Lift/session_1.h5", "ur5e/Lift/session_0.h5"):
        for report in replay(raw / name):
            assert report.ok, report.summary()
            assert report.state_max_error == 0.0, report.summary()
            assert report.action_max_error <= 1e-9, report.summary()
