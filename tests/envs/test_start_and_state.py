"""Canonical start (task geometry), native start, and the env state = the dataset's state."""

from __future__ import annotations

import numpy as np
import pytest

import xembody.envs as xe
from xembody.envs.env import XEmbodyEnv
from xembody.errors import ConfigError
from xembody.normalize.rotations import Q_REF_XYZW
from xembody.normalize.state import state_from_joints
from xembody.robots.registry import load_registry

ARMS = ("panda", "ur5e", "kinova3", "iiwa", "jaco", "sawyer", "xarm7")


def _angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    c = (np.trace(R_a @ R_b.T) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


@pytest.fixture(scope="module")
def arms() -> dict[str, XEmbodyEnv]:
    envs = {name: xe.make("Lift", name, obs_mode="lowdim") for name in ARMS}
    yield envs
    for env in envs.values():
        env.close()


@pytest.mark.parametrize("seed", [0, 7])
def test_every_arm_starts_at_the_same_tcp_pose(arms: dict[str, XEmbodyEnv], seed: int) -> None:
    poses = {}
    for name, env in arms.items():
        env.reset(seed=seed)
        poses[name] = env.unwrapped.fk_T_canonical_tcp()
        # the simulator's own grip site agrees with the URDF pose (the arm really is there)
        site = env.unwrapped.sim_T_canonical_site() @ env.unwrapped.T_site_tcp
        assert np.linalg.norm(site[:3, 3] - poses[name][:3, 3]) < 1e-6
    ref = poses["panda"]
    for name, T in poses.items():
        assert np.linalg.norm(T[:3, 3] - ref[:3, 3]) < 0.002, name
        assert _angle_deg(T[:3, :3], ref[:3, :3]) < 1.0, name
    # the pose is the task's start moved by the seeded perturbation (<= 2 std = 2 cm, 0.06 rad)
    nominal = arms["panda"].unwrapped.task.start_pose()
    assert 0 < np.linalg.norm(ref[:3, 3] - nominal[:3, 3]) < 0.02 * np.sqrt(3) + 1e-9
    assert _angle_deg(ref[:3, :3], nominal[:3, :3]) < np.degrees(0.06 * np.sqrt(3))


def test_perturbation_differs_between_seeds(arms: dict[str, XEmbodyEnv]) -> None:
    env = arms["ur5e"]
    env.reset(seed=0)
    a = env.unwrapped.fk_T_canonical_tcp()
    env.reset(seed=1)
    b = env.unwrapped.fk_T_canonical_tcp()
    assert np.linalg.norm(a[:3, 3] - b[:3, 3]) > 1e-4


def test_native_start_keeps_robosuites_joints() -> None:
    starts = {}
    for name in ("panda", "ur5e"):
        env = xe.make("Lift", name, obs_mode="lowdim", start="native")
        obs, _ = env.reset(seed=0)
        starts[name] = obs["state"][:3]
        assert env.unwrapped.start == "native"
        env.close()
    # robosuite's own home poses: panda's TCP ~12 cm ahead of ur5e's
    assert np.linalg.norm(starts["panda"] - starts["ur5e"]) > 0.05
    with pytest.raises(ConfigError, match=r"start: expected one of \['canonical', 'native'\]"):
        xe.make("Lift", "panda", obs_mode="lowdim", start="home")


def test_obs_state_equals_the_dataset_state_for_the_same_joints(
    arms: dict[str, XEmbodyEnv],
) -> None:
    registry = load_registry()
    for name, env in arms.items():
        obs, _ = env.reset(seed=3)
        expert = xe.make_expert("Lift", seed=3)
        expert.reset()
        for _ in range(40):  # through the approach and the closing of the fingers
            obs, *_ = env.step(expert.act(obs))
        inner = env.unwrapped
        state = state_from_joints(
            registry[name], inner.joint_state()[None], inner.gripper_qpos()[None]
        )[0]
        np.testing.assert_allclose(obs["state"], state, atol=1e-6, err_msg=name)
        # the state's hemisphere rule: continuous around gripper-down
        assert float(obs["state"][3:7] @ Q_REF_XYZW) >= 0.0


def test_physical_width_at_grasp_agrees_across_grippers() -> None:
    """On the same cube, a prismatic (panda) and a linkage gripper (ur5e) read the same gap.

    The former linear map of ur5e's Robotiq driver joint read 16.5 mm on the ~40 mm cube.
    """
    widths = {}
    for name in ("panda", "ur5e"):
        env = xe.make("Lift", name, obs_mode="lowdim")
        expert = xe.make_expert("Lift", seed=0)
        expert.reset()
        obs, _ = env.reset(seed=0)
        closed_at = None
        for t in range(200):
            action = expert.act(obs)
            obs, *_ = env.step(action)
            if action[6] < 0.5 and closed_at is None:
                closed_at = t
            if closed_at is not None and t == closed_at + 12:
                widths[name] = float(obs["state"][7])
                break
        env.close()
    assert 0.035 < widths["panda"] < 0.043
    assert abs(widths["panda"] - widths["ur5e"]) < 0.003, widths


def test_canonical_start_has_the_fingers_open_and_held_open(arms: dict[str, XEmbodyEnv]) -> None:
    """robosuite resets panda's fingers half open (41 mm), the Robotiq's fully open (99 mm), and
    every gripper's command integrator to half closed; the canonical start is open to the common
    80 mm and stays so under an open command."""
    registry = load_registry()
    hold_open = np.array([0, 0, 0, 0, 0, 0, 1], dtype=np.float32)
    for name in ("panda", "ur5e", "jaco"):
        env = arms[name]
        obs, _ = env.reset(seed=0)
        widths = [float(obs["state"][7])]
        for _ in range(5):
            obs, *_ = env.step(hold_open)
            widths.append(float(obs["state"][7]))
        # opening 1.0 = 80 mm on every gripper (or its widest): within 4 mm of it
        hi = registry[name].gripper.width_range[1]
        assert abs(widths[0] - min(0.08, hi)) < 0.004, (name, widths[0])
        assert max(widths) - min(widths) < 1e-3, (name, widths)


#: built-in arms that reach LiftNear's and LiftLow's cube (iiwa does not: by IK it misses
#: LiftNear's grasp poses by up to 72 mm, and every one of LiftLow's)
NEAR_ARMS = ("panda", "ur5e", "kinova3")


@pytest.mark.parametrize("task", ["LiftNear", "LiftLow"])
def test_small_arm_lifts_put_the_cube_and_the_start_in_front_of_every_arm(task: str) -> None:
    """LiftNear and LiftLow (for small arms) are Lift with the cube 0.35 and 0.25 m in front of
    the base: the same start on every arm for the same seed, the cube inside the region collect
    checks for reach."""
    from xembody.tasks import get_task

    (x0, x1), (y0, y1), _ = get_task(task).reach_region
    starts = {}
    for name in NEAR_ARMS:
        env = xe.make(task, name, obs_mode="lowdim")
        try:
            for seed in range(4):
                obs, _ = env.reset(seed=seed)
                cube = obs["object_state"][:3]
                assert x0 <= cube[0] <= x1 and y0 <= cube[1] <= y1, (name, seed, cube)
                starts[name, seed] = env.fk_T_canonical_tcp()
                assert not env.arm_contacts(obs["joint_state"].astype(np.float64)), name
        finally:
            env.close()
    for (name, seed), T in starts.items():
        ref = starts["panda", seed]
        assert np.linalg.norm(T[:3, 3] - ref[:3, 3]) < 0.002, name
        assert _angle_deg(T[:3, :3], ref[:3, :3]) < 1.0, name
    nominal = xe.get_task(task).start_pose()
    assert np.linalg.norm(starts["panda", 0][:3, 3] - nominal[:3, 3]) < 0.02 * np.sqrt(3) + 1e-9


def test_the_start_posture_leaves_joint_range_at_the_grasp_poses(
    arms: dict[str, XEmbodyEnv],
) -> None:
    """An arm keeps its usual posture (IK from robosuite's initial joints) where that posture
    leaves every joint range at the task's grasp poses (every arm on Lift); Panda's usual posture
    on LiftLow reaches the near cubes only with its elbow and wrist at their limits, and its
    start takes another, contact-free, with range left."""
    from xembody.envs.env import START_LIMIT_MARGIN

    for name, env in arms.items():
        usual, _ = env.contact_free_ik(env.task.start_pose(), env._home_qpos)
        assert usual is not None and env.limit_margin(usual) >= START_LIMIT_MARGIN, name
        np.testing.assert_array_equal(env.nominal_start(), usual, err_msg=name)
    env = xe.make("LiftLow", "panda", obs_mode="lowdim")
    try:
        usual, _ = env.contact_free_ik(env.task.start_pose(), env._home_qpos)
        assert usual is not None and env.limit_margin(usual) < START_LIMIT_MARGIN
        assert env.limit_margin(env.nominal_start()) >= 2 * START_LIMIT_MARGIN
        obs, _ = env.reset(seed=0)
        assert not env.arm_contacts(obs["joint_state"].astype(np.float64))
        T = env.fk_T_canonical_tcp()
        assert np.linalg.norm(T[:3, 3] - env.task.start_pose()[:3, 3]) < 0.05
    finally:
        env.close()


def test_lift_low_expert_hovers_and_lifts_low() -> None:
    """LiftLow's expert (Lift's, with the task's hover 4.5 cm and lift 5 cm) lifts the cube on
    panda without the TCP rising above the hover height more than the lift needs: with Lift's
    10 cm hover it would pass z = +0.01 m."""
    spec = xe.get_task("LiftLow")
    assert (spec.hover, spec.lift) == (0.045, 0.05)
    env = xe.make("LiftLow", "panda", obs_mode="lowdim")
    expert = xe.make_expert("LiftLow", seed=0)
    try:
        obs, _ = env.reset(seed=3)
        expert.reset()
        cube_z = float(obs["object_state"][2])
        heights, success = [], False
        for _ in range(spec.horizon):
            obs, _, success, truncated, _ = env.step(expert.act(obs))
            heights.append(float(obs["state"][2]))
            if success or truncated:
                break
    finally:
        env.close()
    assert success
    assert max(heights[5:]) < cube_z + spec.lift + 0.02


def test_arm_contacts_names_the_bodies_an_arm_pose_touches(arms: dict[str, XEmbodyEnv]) -> None:
    """The canonical start never takes an IK solution that touches the arm, its mount or the
    table: the contact check that guards it finds a pose folded onto the pedestal."""
    env = arms["panda"].unwrapped
    env.reset(seed=0)
    assert env.arm_contacts(env.start_joints(env.task.start_pose())) == []
    folded = np.array([-1.97, 1.66, 0.09, -2.72, 0.72, 2.91, 0.65])
    touching = env.arm_contacts(folded)
    assert "fixed_mount0_pedestal-robot0_link5" in touching
    assert "robot0_link0-robot0_link5" in touching  # the arm on itself


def test_grasp_poses_are_checked_for_contacts_and_payload(arms: dict[str, XEmbodyEnv]) -> None:
    """Before collection a URDF arm's grasp poses must be contact-free and within its motors:
    panda holds Lift's cube with margin, not a 30 kg one (its shoulder, joint 2, at 80 N m)."""
    import mujoco

    from xembody.envs.limits import grasp_pose_problems
    from xembody.tasks import get_task

    env = arms["panda"].unwrapped
    env.reset(seed=0)
    assert grasp_pose_problems(env, get_task("Lift").reach_region) == []
    m = env.model
    cube = m.body("cube_main").id
    mass = float(m.body_mass[cube])
    try:
        m.body_mass[cube] = 30.0
        mujoco.mj_setConst(m, env.data)
        (problem,) = grasp_pose_problems(env, get_task("Lift").reach_region)
    finally:
        m.body_mass[cube] = mass
        mujoco.mj_setConst(m, env.data)
    assert problem.startswith("robot 'panda' cannot do task 'Lift': payload: holding the 30.000 kg")
    assert "joint 2" in problem and "of 80 N m; at most 80%" in problem
