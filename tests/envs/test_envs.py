"""xembody.envs: Gymnasium ids, spaces, seeding, images, FK state, calibration and experts."""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import xembody.envs as xe
from xembody.envs.calibration import calibrate, format_reports
from xembody.envs.control import TargetPoseTracker
from xembody.errors import ConfigError, UnknownEmbodimentError
from xembody.normalize.actions import decode_rotation_delta, encode_rotation_delta
from xembody.tasks import robosuite_tasks

HOLD = np.array([0, 0, 0, 0, 0, 0, 1], dtype=np.float32)


@pytest.fixture(scope="module")
def panda() -> xe.XEmbodyEnv:
    env = xe.make("Lift", "panda", obs_mode="lowdim")
    yield env
    env.close()


@pytest.fixture(scope="module")
def ur5e() -> xe.XEmbodyEnv:
    env = xe.make("Lift", "ur5e", obs_mode="lowdim")
    yield env
    env.close()


def test_import_is_light_and_registers_every_id() -> None:
    code = (
        "import sys, gymnasium, xembody.envs as xe\n"
        "heavy = [m for m in ('robosuite', 'mujoco', 'torch', 'tensorflow') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
        "ids = set(i for i in gymnasium.registry if i.startswith('xembody/'))\n"
        "missing = set(xe.env_ids()) - ids\n"
        "assert not missing, missing\n"
        "print(len(xe.env_ids()))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    tasks = robosuite_tasks()
    unreachable = sum(len(t.unreachable) for t in tasks.values())
    assert int(out.stdout.strip()) == len(tasks) * len(xe.BUILTIN_SIM_ROBOTS) - unreachable
    assert "xembody/Lift-Panda-v0" in xe.env_ids()
    assert "xembody/LiftNear-UR5e-v0" in xe.env_ids()
    assert "xembody/LiftNear-IIWA-v0" not in xe.env_ids()  # it cannot reach the near cube
    assert "xembody/LiftLow-Jaco-v0" in xe.env_ids()
    assert "xembody/LiftLow-IIWA-v0" not in xe.env_ids()
    assert gym.spec("xembody/Stack-XArm7-v0").entry_point == "xembody.envs.env:XEmbodyEnv"


@pytest.mark.parametrize("gid", xe.env_ids())
def test_check_env_every_id_lowdim(gid: str) -> None:
    env = gym.make(gid, obs_mode="lowdim").unwrapped
    try:
        check_env(env, skip_render_check=True)
        obs, info = env.reset(seed=1)
        assert set(obs) == {"state", "joint_state", "object_state"}
        assert obs["object_state"].shape == (7 * len(env.task.objects),)
        assert info["raw_action"].shape[0] >= 7 and info["language_instruction"]
    finally:
        env.close()


def test_rgb_env_checks_and_images_are_upright() -> None:
    env = xe.make("Lift", "panda", image_size=64)
    try:
        check_env(env, skip_render_check=True)
        obs, _ = env.reset(seed=0)
        for key in ("image", "wrist_image"):
            assert obs[key].shape == (64, 64, 3) and obs[key].dtype == np.uint8
        raw = env.rs_env._get_observations(force_update=True)["agentview_image"]
        assert np.array_equal(env._observe(env.rs_env._get_observations())["image"], raw[::-1])

        def red_row(image: np.ndarray) -> float:
            rgb = image.astype(int)
            mask = (
                (rgb[..., 0] > 60)
                & (rgb[..., 0] > 2 * rgb[..., 1])
                & (rgb[..., 0] > 2 * rgb[..., 2])
            )
            assert mask.sum() > 3, "the red cube is not in view"
            return float(np.nonzero(mask)[0].mean())

        before = red_row(obs["image"])
        sim = env.rs_env.sim
        adr = sim.model.get_joint_qpos_addr(env.rs_env.cube.joints[0])[0]
        sim.data.qpos[adr + 2] += 0.15  # lift the cube by 15 cm
        sim.forward()
        after = red_row(env._observe(env.rs_env._get_observations(force_update=True))["image"])
        assert after < before - 2, "raising the cube must move it up the (upright) image"
    finally:
        env.close()


def test_same_seed_same_episode(panda: xe.XEmbodyEnv) -> None:
    def rollout(seed: int) -> list[np.ndarray]:
        obs, _ = panda.reset(seed=seed)
        out = [obs["object_state"].copy(), obs["joint_state"].copy()]
        for k in range(5):
            obs, *_ = panda.step(np.array([0.3, -0.2, 0.1, 0, 0, 0.1, k % 2], np.float32))
        return [*out, obs["state"].copy()]

    a, b, c = rollout(7), rollout(7), rollout(8)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.allclose(a[0][:2], c[0][:2]), "another seed must place the cube elsewhere"


def test_every_env_of_a_task_and_robot_is_the_same_scene(panda: xe.XEmbodyEnv) -> None:
    """A second env (built later, in the same process) replays a seed exactly: robosuite's
    construction-time randomization (Lift's cube size) is seeded, and each env keeps its own XML
    (robosuite's ``get_xml`` returns the model parsed last in the process)."""
    other = xe.make("Lift", "panda", obs_mode="lowdim")
    ur5e = xe.make("Lift", "ur5e", obs_mode="lowdim")  # parsed last
    try:
        assert other.unwrapped.model_xml() == panda.unwrapped.model_xml()
        assert "robot0_shoulder_pan_joint" in ur5e.unwrapped.model_xml()
        assert "robot0_shoulder_pan_joint" not in other.unwrapped.model_xml()
        action = np.array([0.2, 0.1, -0.3, 0, 0, 0, 0.0], np.float32)
        runs = []
        for env in (panda, other):
            obs, _ = env.reset(seed=3)
            for _ in range(30):  # down onto the cube: contacts amplify any scene difference
                obs, *_ = env.step(action)
            runs.append((obs["object_state"].copy(), obs["joint_state"].copy()))
        for x, y in zip(*runs, strict=True):
            np.testing.assert_array_equal(x, y)
    finally:
        other.close()
        ur5e.close()


def test_state_is_urdf_fk_of_joint_state(panda: xe.XEmbodyEnv, ur5e: xe.XEmbodyEnv) -> None:
    from xembody.normalize.state import state_quat_xyzw
    from xembody.robots import get_robot
    from xembody.robots.kinematics import kinematics_for

    rng = np.random.default_rng(0)
    for env in (panda, ur5e):
        assert env.robot.config is not None, f"{env.robot.name} is not in the registry"
        kin = kinematics_for(get_robot(env.robot.name))
        obs, _ = env.reset(seed=2)
        for _ in range(15):
            a = np.concatenate([rng.uniform(-0.4, 0.4, 6), [rng.uniform()]]).astype(np.float32)
            obs, *_ = env.step(a)
            T = kin.fk(obs["joint_state"].astype(np.float64))
            np.testing.assert_allclose(obs["state"][:3], T[:3, 3], atol=1e-5)
            np.testing.assert_allclose(obs["state"][3:7], state_quat_xyzw(T[:3, :3]), atol=1e-4)
            # consistency with the simulator's own grip site: a fixed offset, within 1 mm
            T_sim = env.sim_T_canonical_site() @ env.T_site_tcp
            assert np.linalg.norm(T_sim[:3, 3] - T[:3, 3]) < 1e-3
        lo, hi = env.robot.config.gripper.width_range
        assert lo - 1e-6 <= obs["state"][7] <= hi + 1e-6


@pytest.mark.parametrize("fixture", ["panda", "ur5e"])
def test_calibration_within_tolerance(fixture: str, request: pytest.FixtureRequest) -> None:
    env = request.getfixturevalue(fixture)
    rep = calibrate(env.robot.name, axes=("x", "yaw"), hold_steps=100, env=env)
    table = format_reports([rep])
    assert rep.passed, table
    for row in rep.rows:
        assert abs(row.error_pct) <= 10.0 and row.commanded > 0
    assert rep.hold_rot_drift_deg < 1.0
    assert f"{env.robot.name}: PASS" in table
    # the gripper in free space: the common open gap (80 mm, or the widest), closed, how long
    g = rep.gripper
    assert g is not None and g.robot == env.robot.name
    assert 0.075 < g.opened < 0.083 and g.closed < 0.005
    assert g.table[0] == max(g.table) and g.table[-1] == min(g.table)  # open -> closed
    # the width settles (within SETTLED_M of where it ends) inside the 30-step window
    assert 3 <= g.close_steps < 30 and 3 <= g.open_steps < 30
    assert "command 0 / .25 / .5 / .75 / 1 -> gap mm" in table


@pytest.mark.parametrize("fixture", ["panda", "ur5e"])
def test_lift_expert_succeeds(fixture: str, request: pytest.FixtureRequest) -> None:
    env = request.getfixturevalue(fixture)
    expert = xe.make_expert("Lift", seed=0)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        expert.reset()
        for _ in range(env.horizon):
            obs, reward, terminated, truncated, info = env.step(expert.act(obs))
            if terminated or truncated:
                break
        assert terminated and info["success"] and reward == 1.0, f"seed {seed}"


def test_failure_fraction_makes_episodes_fail(panda: xe.XEmbodyEnv) -> None:
    expert = xe.make_expert("Lift", seed=1, failure_fraction=1.0)
    modes = set()
    for seed in range(2):
        obs, _ = panda.reset(seed=seed)
        expert.reset()
        assert expert.will_fail
        modes.add(expert.ep.failure)
        for _ in range(120):
            obs, _, terminated, _, info = panda.step(expert.act(obs))
            assert not terminated
    assert not info["success"]
    never = xe.make_expert("Lift", seed=1, failure_fraction=0.0)
    never.reset()
    assert not never.will_fail


def test_tracker_integrates_deltas_exactly() -> None:
    tracker = TargetPoseTracker(max_lead=10.0, max_lead_rot=10.0)
    T0 = np.eye(4)
    tracker.reset(T0)
    a = np.array([0.2, -0.4, 0.1, 0.1, -0.2, 0.3, 1.0])
    for _ in range(3):
        T = tracker.update(a, tracker.T_target)
    np.testing.assert_allclose(T[:3, 3], 3 * a[:3] * 0.05)
    R1 = decode_rotation_delta(a[3:6] * 0.5, "rpy")
    np.testing.assert_allclose(T[:3, :3], R1 @ R1 @ R1, atol=1e-12)
    np.testing.assert_allclose(encode_rotation_delta(R1, "rpy"), a[3:6] * 0.5, atol=1e-12)
    lead = TargetPoseTracker(max_lead=0.03)
    lead.reset(T0)
    assert np.linalg.norm(lead.update(np.array([1.0, 1, 0, 0, 0, 0, 0]), T0)[:3, 3]) <= 0.03 + 1e-12


def test_errors_name_field_and_suggest(panda: xe.XEmbodyEnv) -> None:
    with pytest.raises(
        ConfigError, match=r"task: expected one of .* found 'Lfit' \(did you mean 'Lift'\?\)"
    ):
        xe.make("Lfit", "panda")
    with pytest.raises(
        UnknownEmbodimentError,
        match=r"robot: expected a registered robot.*'pandaa'.*did you mean 'panda'",
    ):
        xe.XEmbodyEnv("Lift", "pandaa")
    with pytest.raises(
        ConfigError, match=r"obs_mode: expected one of \['rgb', 'lowdim'\], found 'depth'"
    ):
        xe.make("Lift", "panda", obs_mode="depth")
    with pytest.raises(ConfigError, match=r"action: expected shape \(7,\), found \(6,\)"):
        panda.step(np.zeros(6, np.float32))
    with pytest.raises(
        ConfigError, match=r"failure_fraction: expected a number in \[0, 1\], found 1.5"
    ):
        xe.make_expert("Lift", 0, failure_fraction=1.5)


def test_gripper_calibration_renders_no_frames(monkeypatch: pytest.MonkeyPatch) -> None:
    """A camera env's gripper calibration (hundreds of robosuite steps at creation) renders no
    camera frame, and measures exactly what a camera-less env measures."""
    import mujoco

    import xembody.envs.env as env_module

    measured = []
    for image_size in (None, 16):
        monkeypatch.setattr(env_module, "_GRIPPER_CALIBRATIONS", {})
        frames: list[int] = []
        render = mujoco.mjr_render

        def counted(
            *args: object, _render: Any = render, _frames: list = frames, **kw: Any
        ) -> None:
            _frames.append(1)
            _render(*args, **kw)

        monkeypatch.setattr(mujoco, "mjr_render", counted)
        kw: dict = {"obs_mode": "lowdim"} if image_size is None else {"image_size": image_size}
        env = xe.make("Lift", "panda", **kw)
        monkeypatch.setattr(mujoco, "mjr_render", render)
        ((calibration, q_open),) = env_module._GRIPPER_CALIBRATIONS.values()
        measured.append((calibration, q_open, len(frames)))
        env.close()
    (a, qa, none), (b, qb, frames_with_cameras) = measured
    assert none == 0 and 0 < frames_with_cameras <= 8  # the resets' frames, 2 cameras
    for field in ("c_open", "c_closed", "t", "gap"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    np.testing.assert_array_equal(qa, qb)
