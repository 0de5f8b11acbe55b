"""xembody.envs.fetch: gymnasium-robotics Fetch in the common spaces (ids, spaces, masking, expert)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import xembody.envs as xe
from xembody.envs.fetch import FETCH_TASKS, FetchEnv, fetch_env_id
from xembody.errors import ConfigError, UnknownEmbodimentError
from xembody.robots import get_robot

HOLD = np.array([0, 0, 0, 0, 0, 0, 1], dtype=np.float32)
R_DOWN = np.diag([1.0, -1.0, -1.0])


@pytest.fixture(scope="module")
def lift() -> Iterator[FetchEnv]:
    env = xe.make("Lift", "fetch", obs_mode="lowdim")
    yield env
    env.close()


def test_ids_are_registered() -> None:
    for task in FETCH_TASKS:
        spec = gym.spec(fetch_env_id(task))
        assert spec.entry_point == "xembody.envs.fetch:FetchEnv"
    assert fetch_env_id("Lift") == "xembody/Lift-Fetch-v0"


@pytest.mark.parametrize("task", ["Lift", "Reach"])
def test_check_env_rgb(task: str) -> None:
    env = gym.make(fetch_env_id(task), image_size=32).unwrapped
    assert isinstance(env, FetchEnv)
    try:
        check_env(env, skip_render_check=True)
        obs, info = env.reset(seed=2)
        assert set(obs) == {"image", "wrist_image", "state", "joint_state", "object_state"}
        assert obs["image"].shape == (32, 32, 3) and obs["image"].std() > 5
        assert not obs["wrist_image"].any()  # no wrist camera: zeros
        assert env.recorded_cameras == ("image",) and not env.has_wrist_camera
        assert info["raw_action"].shape == (4,) and info["language_instruction"]
    finally:
        env.close()


def test_optional_gripper_camera() -> None:
    env = FetchEnv("Lift", image_size=32, cameras=("wrist_image",), wrist_camera=True)
    try:
        obs, _ = env.reset(seed=0)
        assert env.has_wrist_camera and env.recorded_cameras == ("wrist_image",)
        assert obs["wrist_image"].mean() > 50  # rendered (it looks down at the white table)
    finally:
        env.close()


def test_state_is_urdf_fk_and_matches_the_sim(lift: FetchEnv) -> None:
    obs, _ = lift.reset(seed=4)
    for _ in range(5):
        obs, *_ = lift.step(np.array([0.2, -0.1, -0.2, 0, 0, 0, 0], dtype=np.float32))
    T_site = lift.sim_T_canonical_site()
    np.testing.assert_allclose(obs["state"][:3], T_site[:3, 3], atol=2e-6)
    T_fk = lift.fk_T_canonical_tcp()
    np.testing.assert_allclose(T_fk, lift.fk_T_canonical_tcp(obs["joint_state"]), atol=1e-5)
    assert np.degrees(np.arccos((np.trace(T_fk[:3, :3] @ R_DOWN.T) - 1) / 2)) < 3.0
    assert 0.0 <= obs["state"][7] <= 0.102
    # the block rests on the table: its centre 2.5 cm above the table top (canonical z -0.3646)
    obs, _ = lift.reset(seed=4)
    assert obs["object_state"][2] == pytest.approx(-0.3646 + 0.025, abs=2e-3)
    assert obs["object_state"][6] == pytest.approx(1.0, abs=1e-4)


def test_rotation_dims_are_ignored_and_raw_action_is_native(lift: FetchEnv) -> None:
    rng = np.random.default_rng(0)
    trans = rng.uniform(-0.3, 0.3, (8, 3))
    runs = []
    for rot in (0.0, 0.8):
        lift.reset(seed=7)
        q, raws = [], []
        for t in trans:
            a = np.concatenate([t, [rot, -rot, rot], [0.3]]).astype(np.float32)
            obs, _, _, _, info = lift.step(a)
            q.append(obs["joint_state"])
            raws.append(info["raw_action"])
        runs.append((np.stack(q), np.stack(raws)))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    raw = runs[0][1]
    assert raw.shape == (8, 4) and np.all(np.abs(raw[:, :3]) <= 1.0)
    np.testing.assert_allclose(raw[:, 3], 2 * 0.3 - 1, atol=1e-6)  # opening 0.3 -> native -0.4


def test_translation_scale_is_honoured(lift: FetchEnv) -> None:
    """0.3 units per step for 10 steps moves the TCP 10 * 0.3 * 0.05 m (native units do not)."""
    for axis in range(3):
        obs, _ = lift.reset(seed=0)
        p0 = obs["state"][:3].astype(np.float64)
        a = HOLD.copy()
        a[axis] = 0.3 if axis < 2 else -0.3
        for _ in range(10):
            obs, *_ = lift.step(a)
        for _ in range(10):
            obs, *_ = lift.step(HOLD)
        moved = obs["state"][:3] - p0
        assert moved[axis] == pytest.approx(a[axis] * 0.5, rel=0.03)
        assert np.linalg.norm(np.delete(moved, axis)) < 0.003


def test_lift_expert_succeeds(lift: FetchEnv) -> None:
    for seed in (0, 1, 2):
        expert = xe.make_expert("Lift", seed=seed)
        expert.reset()
        obs, _ = lift.reset(seed=seed)
        z0 = obs["object_state"][2]
        for _ in range(lift.horizon):
            obs, reward, term, trunc, info = lift.step(expert.act(obs))
            if term or trunc:
                break
        assert term and reward == 1.0 and info["success"], seed
        assert obs["object_state"][2] > z0 + 0.04


def test_block_left_alone_is_no_success(lift: FetchEnv) -> None:
    lift.reset(seed=3)
    for _ in range(5):
        _, reward, term, _trunc, _ = lift.step(HOLD)
        assert not term and reward == 0.0


def test_reach_with_a_proportional_controller() -> None:
    env = xe.make("Reach", "fetch", obs_mode="lowdim")
    try:
        obs, _ = env.reset(seed=5)
        for _ in range(env.horizon):
            d = (obs["object_state"][:3] - obs["state"][:3]) / 0.05 * 0.3
            a = np.concatenate([np.clip(d, -0.3, 0.3), [0, 0, 0, 1]]).astype(np.float32)
            obs, reward, term, trunc, _ = env.step(a)
            if term or trunc:
                break
        assert term and reward == 1.0
        assert np.linalg.norm(obs["object_state"][:3] - obs["state"][:3]) < 0.05
    finally:
        env.close()


def test_errors() -> None:
    with pytest.raises(ConfigError, match=r"task: expected one of \['Lift', 'Reach'\] on Fetch"):
        FetchEnv("Stack")
    with pytest.raises(
        UnknownEmbodimentError, match=r"robot 'panda'.*must be 'gymnasium_robotics'"
    ):
        FetchEnv("Lift", "panda")
    with pytest.raises(ConfigError, match=r"cameras: expected names from"):
        FetchEnv("Lift", cameras=("eye",))


def test_step_rejects_bad_actions(lift: FetchEnv) -> None:
    lift.reset(seed=0)
    with pytest.raises(ConfigError, match=r"action: expected shape \(7,\), found \(4,\)"):
        lift.step(np.zeros(4, dtype=np.float32))
    with pytest.raises(ConfigError, match=r"action: expected finite numbers"):
        lift.step(np.full(7, np.nan, dtype=np.float32))


def test_worker_records_and_replays_a_fetch_episode(tmp_path: Path) -> None:
    from xembody.collect import worker
    from xembody.collect.recording import read_episode
    from xembody.collect.replay import replay
    from xembody.collect.schedule import EpisodeJob
    from xembody.collect.worker import WorkerOptions, record_episode

    job = EpisodeJob(task="Lift", robot="fetch", session=0, episode_id=0, seed=11)
    options = WorkerOptions(image_size=32, failure_fraction=0.0, start="native")
    result = record_episode(job, str(tmp_path), options)
    assert result.success
    episode = read_episode(result.part, 0)
    assert set(episode.images) == {"image"}  # the zero wrist image is not recorded
    assert episode.joint_positions.shape == (result.steps, 7)
    assert episode.raw_action.shape == (result.steps, 4)
    assert episode.gripper_qpos.shape == (result.steps, 2)
    assert tuple(episode.meta.joint_names) == get_robot("fetch").joint_names
    (report,) = replay(result.part, 0)
    assert report.ok, report.summary()
    for key in [k for k in worker._ENVS if k[1] == "fetch"]:  # close the worker's cached env
        worker._ENVS.pop(key).close()
