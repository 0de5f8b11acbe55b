"""End-effector-only episodes (no joints): the recording format, the build and the validator.

One robot's pick recordings are rewritten as an ingest through a card writes them (the 8-D state
and the action, no joint arrays). The build stores them as recorded, marks their joint state
absent, and the validator reports every check that needs the joints as n/a for them (never as
passed), while the checks on state and action still run and still fail on a corrupted action.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from validate_recordings import NAME, TASK, build_all, task_episodes

from xembody.collect.checks import check_episode
from xembody.collect.recording import Episode, RecordingWriter, read_episode, recording_path
from xembody.errors import RecordingError
from xembody.normalize.steps import steps_from_joints
from xembody.robots.registry import load_registry
from xembody.validate import validate_dataset, validate_raw

JOINT_CHECKS = ("physics.joint_limits", "physics.fk", "physics.actions", "numbers.clipping")


def end_effector_only(config, episode: Episode, *, corrupt_dy: bool = False) -> Episode:
    """``episode`` without its joints: the state and the (unclipped, scaled) action stored."""
    steps = steps_from_joints(
        config, episode.joint_positions, episode.gripper_qpos, episode.common_action[:, 6]
    )
    bounds = np.array([0.05] * 3 + [0.5] * 3 + [1.0])
    action = steps.raw / bounds
    if corrupt_dy:
        action[:, 1] *= -1.0
    T = episode.num_steps
    return dataclasses.replace(
        episode,
        joint_positions=np.zeros((T, 0)),
        joint_velocities=np.zeros((T, 0)),
        gripper_qpos=np.zeros((T, 0)),
        common_action=action,
        state=np.asarray(steps.state, dtype=np.float64),
    )


def _write(raw: Path, config, episodes: list[Episode], session: int) -> None:
    path = recording_path(raw, config.name, TASK, session)
    with RecordingWriter(path, robot=config.name, task=TASK, session=session) as writer:
        for ep in episodes:
            writer.append(ep)


@pytest.fixture(scope="module")
def raws(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    registry = load_registry()
    panda, ur5e = registry["panda"], registry["ur5e"]
    out = {}
    for name, corrupt in (("clean", False), ("flipped", True)):
        raw = tmp_path_factory.mktemp(f"ee_only_{name}")
        for session in range(2):
            _write(raw, panda, task_episodes(panda, session=session, episodes=2, steps=30), session)
            eps = task_episodes(ur5e, session=session, episodes=2, steps=30)
            _write(
                raw, ur5e, [end_effector_only(ur5e, e, corrupt_dy=corrupt) for e in eps], session
            )
        out[name] = raw
    return out


def test_recording_round_trip_and_checks(raws: dict[str, Path]) -> None:
    config = load_registry()["ur5e"]
    path = recording_path(raws["clean"], "ur5e", TASK, 0)
    episode = read_episode(path, 0)
    assert not episode.has_joints
    assert episode.state is not None and episode.state.shape == (30, 8)
    assert episode.joint_positions.shape == (30, 0)
    assert check_episode(config, episode) == []
    far = episode.state.copy()
    far[5, :3] = [5.0, 0.0, 0.0]
    assert any(
        "workspace" in r for r in check_episode(config, dataclasses.replace(episode, state=far))
    )
    mm = episode.state.copy()
    mm[:, 7] *= 1000.0
    reasons = check_episode(config, dataclasses.replace(episode, state=mm))
    assert any("looks like millimetres" in r for r in reasons)
    with pytest.raises(RecordingError, match=r"field 'state': expected shape \(30, 8\)"):
        dataclasses.replace(episode, state=episode.state[:, :7])


def _by(report, check: str, robot: str) -> list[str]:
    return [f.severity for f in report.findings if f.check == check and f.embodiment == robot]


@pytest.fixture(scope="module")
def built(raws: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return {k: build_all(v, tmp_path_factory.mktemp(f"ee_built_{k}")) for k, v in raws.items()}


def test_build_stores_the_recorded_state_and_marks_the_joints_absent(
    raws: dict[str, Path], built: dict[str, Path]
) -> None:
    import tensorflow_datasets as tfds

    ds = tfds.load(NAME, split="all", data_dir=str(built["clean"]), download=False)
    seen = {"panda": 0, "ur5e": 0}
    for example in tfds.as_numpy(ds):
        meta = example["episode_metadata"]
        robot = meta["embodiment"].decode()
        steps = example["steps"]
        state = np.stack([s["observation"]["state"] for s in steps])
        joints = np.stack([s["observation"]["joint_state"] for s in steps])
        mask = np.stack([s["observation"]["joint_state_mask"] for s in steps])
        seen[robot] += 1
        if robot == "ur5e":
            assert not meta["has_joint_state"]
            assert not joints.any() and not mask.any()
            key = meta["episode_id"].decode().split("/")
            recorded = read_episode(
                recording_path(raws["clean"], "ur5e", TASK, int(key[2].split("_")[1])),
                int(key[3].split("_")[1]),
            )
            assert recorded.state is not None
            # no pose after the last action: the first T-1 steps (executed_episode), the last
            # recorded state as episode_metadata/final_state
            np.testing.assert_allclose(state, recorded.state[:-1].astype(np.float32), atol=0)
            np.testing.assert_allclose(meta["final_state"], recorded.state[-1].astype(np.float32))
        else:
            assert meta["has_joint_state"] and mask.any()
    assert seen == {"panda": 4, "ur5e": 4}


def test_validator_reports_joint_checks_na_for_end_effector_only(built: dict[str, Path]) -> None:
    report = validate_dataset(NAME, built["clean"])
    for check in JOINT_CHECKS:
        assert "n/a" in _by(report, check, "ur5e"), check
        assert "info" not in _by(report, check, "ur5e"), check
        assert "n/a" not in _by(report, check, "panda"), check
    assert _by(report, "physics.integration", "ur5e") == ["info"]
    for check in ("cross.action_sign", "cross.workspace", "cross.action_range"):
        assert "error" not in _by(report, check, "ur5e"), check
    assert report.ok, [f.message for f in report.errors]


def test_validator_still_catches_a_flipped_action(built: dict[str, Path]) -> None:
    report = validate_dataset(NAME, built["flipped"])
    assert _by(report, "physics.integration", "ur5e") == ["error"]
    assert not report.ok


def test_raw_validation_of_end_effector_only(raws: dict[str, Path]) -> None:
    report = validate_raw(raws["flipped"])
    for check in JOINT_CHECKS:
        assert "n/a" in _by(report, check, "ur5e"), check
    assert _by(report, "physics.integration", "ur5e") == ["error"]


def test_lerobot_export_marks_them_and_plain_ingest_refuses_them(
    built: dict[str, Path], tmp_path: Path
) -> None:
    """A LeRobot export carries the mark; plain ingest does not read zeros as joints."""
    import pyarrow.parquet as pq

    from xembody.interchange import export_lerobot
    from xembody.interchange.ingest import ingest

    out = tmp_path / "lerobot"
    export_lerobot(NAME, out, data_dir=built["clean"])
    table = pq.read_table(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    marks = dict(
        zip(
            table.column("xembody/episode_id").to_pylist(),
            table.column("xembody/has_joint_state").to_pylist(),
            strict=True,
        )
    )
    assert {k.split("/")[0]: v for k, v in marks.items()} == {"panda": True, "ur5e": False}
    with pytest.raises(RecordingError, match=r"field 'xembody/has_joint_state': an end-effector"):
        ingest("ur5e", "lerobot", out, tmp_path / "raw")
    assert not (tmp_path / "raw").exists()
