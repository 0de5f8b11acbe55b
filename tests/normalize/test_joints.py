"""Joint-level state and actions through real URDF kinematics (Panda and UR5).

The cross-embodiment property: two arms with different joints executing the same TCP trajectory
(solved by IK) produce the same 8-D states and 7-D actions.
"""

from __future__ import annotations

import numpy as np
import pytest

from xembody.errors import RecordingError
from xembody.normalize import (
    actions_from_joints,
    actions_from_poses,
    integrate_actions,
    rotvec_to_matrix,
    state_from_joints,
    state_from_poses,
    states_and_actions_from_joints,
    width_to_qpos,
)
from xembody.robots import RobotConfig, matrix_to_quat_xyzw, quat_xyzw_to_matrix

SEEDS = {
    "panda_erd": np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785]),
    "ur5_erd": np.array([np.pi, -1.2, 1.6, -1.97, -1.57, 0.0]),
}


def tcp_trajectory(n: int = 40) -> np.ndarray:
    """A smooth canonical-frame TCP path ``(n, 4, 4)`` in front of the base, gripper down."""
    s = np.linspace(0.0, 1.0, n)
    pos = np.stack([0.45 + 0.1 * s, 0.1 * np.sin(3 * s), 0.3 - 0.1 * s**2], axis=-1)
    rv = np.stack([0.2 * s, -0.15 * s, 0.6 * np.sin(2 * s)], axis=-1)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = rotvec_to_matrix(rv) @ np.diag([1.0, -1.0, -1.0])
    T[:, :3, 3] = pos
    return T


def builtin_robots() -> list[RobotConfig]:
    """Every built-in robosuite arm (they share the test path's workspace; fetch's table sits
    0.37 m below its shoulder and the path is out of its reach)."""
    from xembody.robots import BUILTIN_REGISTRY, read_registry_file

    return [
        cfg
        for _, cfg in sorted(read_registry_file(BUILTIN_REGISTRY).items())
        if cfg.simulator is None or cfg.simulator.backend == "robosuite"
    ]


def solve(cfg: RobotConfig, target: np.ndarray) -> np.ndarray:
    """Joint trajectory ``(T, dof)`` whose TCP follows ``target`` (IK to 1e-10), or fail."""
    from xembody.robots.kinematics import kinematics_for

    kin = kinematics_for(cfg)
    lim = np.array(cfg.joint_limits)
    rng = np.random.default_rng(0)
    seeds = [SEEDS[cfg.name]] if cfg.name in SEEDS else []
    seeds += [np.clip(np.zeros(cfg.dof), lim[:, 0], lim[:, 1]), lim.mean(axis=1)]
    seeds += list(rng.uniform(lim[:, 0], lim[:, 1], size=(16, cfg.dof)))
    for seed in seeds:
        first = kin.ik(target[0], seed, tol_pos=1e-10, tol_rot=1e-10, max_iters=300)
        if not bool(first.converged):
            continue
        res = kin.ik(target, first.q, tol_pos=1e-10, tol_rot=1e-10, max_iters=300, damping=1e-4)
        if res.converged.all():
            return res.q
    raise AssertionError(f"{cfg.name}: IK found no joint trajectory for the test path")


def assert_same_states(s: np.ndarray, ref: np.ndarray, name: str) -> None:
    """Equal 8-D states; the quaternion up to sign only where ``qw`` is ~0 (see state.py).

    At ``qw = 0`` (the gripper-down orientation) ``q`` and ``-q`` both satisfy ``qw >= 0``, so an
    IK residual of 1e-11 decides the sign; elsewhere the stored components must agree.
    """
    np.testing.assert_allclose(s[:, :3], ref[:, :3], atol=1e-6, err_msg=name)
    np.testing.assert_allclose(s[:, 7], ref[:, 7], atol=1e-6, err_msg=name)
    dot = np.abs(np.sum(s[:, 3:7].astype(np.float64) * ref[:, 3:7], axis=-1))
    np.testing.assert_allclose(dot, 1.0, atol=1e-6, err_msg=name)
    stable = np.abs(ref[:, 6]) > 1e-3
    assert stable.sum() >= len(ref) - 2
    np.testing.assert_allclose(s[stable], ref[stable], atol=1e-6, err_msg=name)


@pytest.fixture(scope="module")
def solved(panda: RobotConfig, ur5: RobotConfig) -> dict[str, tuple[RobotConfig, np.ndarray]]:
    target = tcp_trajectory()
    robots = [panda, ur5, *builtin_robots()]
    return {cfg.name: (cfg, solve(cfg, target)) for cfg in robots}


def test_same_tcp_trajectory_gives_same_states_and_actions(solved: dict) -> None:
    target = tcp_trajectory()
    n = target.shape[0]
    # closing, in metres, within every robot's range: each robot has its own qpos -> width map
    lo = max(cfg.gripper.width_range[0] for cfg, _ in solved.values())
    hi = min(cfg.gripper.width_range[1] for cfg, _ in solved.values())
    assert hi - lo > 0.03
    width = np.linspace(hi, lo, n)
    opening = np.linspace(1.0, 0.0, n)
    states, actions, joints = {}, {}, {}
    for name, (cfg, q) in solved.items():
        gq = width_to_qpos(cfg.gripper, width)
        states[name] = state_from_joints(cfg, q, gq)
        actions[name] = actions_from_joints(cfg, q, gq, gripper_open=opening)
        joints[name] = q
    assert joints["panda_erd"].shape[1] != joints["ur5_erd"].shape[1]
    assert len(solved) == 2 + len(builtin_robots())
    ref_state = state_from_poses(target, width)
    for name in solved:
        assert_same_states(states[name], ref_state, name)
        np.testing.assert_allclose(actions[name], actions["panda_erd"], atol=1e-6, err_msg=name)
    ref = actions_from_poses(target, opening)
    np.testing.assert_allclose(actions["panda_erd"], ref, atol=1e-6)
    # the path starts exactly gripper-down, where qw = 0 and the 1.x qw >= 0 rule was ambiguous
    assert abs(float(ref_state[0, 6])) < 1e-6
    # the motion is real: about 1 cm and a few hundredths of a radian per step
    assert 0.002 < np.abs(ref[:, :3]).max() < 0.02 and np.abs(ref[:, 3:6]).max() > 0.01


def test_joint_actions_integrate_back_to_fk(solved: dict) -> None:
    from xembody.robots.kinematics import kinematics_for

    for cfg, q in solved.values():
        T = kinematics_for(cfg).fk(q)
        # the poses the states describe: FK rotations as unit quaternions (FK itself is
        # orthonormal only to ~1e-7 for some URDFs; a rotation cannot reproduce the rest)
        T_rot = T.copy()
        T_rot[:, :3, :3] = quat_xyzw_to_matrix(matrix_to_quat_xyzw(T[:, :3, :3]))
        np.testing.assert_allclose(T_rot, T, atol=1e-5, err_msg=cfg.name)
        for rotation in ("rpy", "axis_angle"):
            a = actions_from_joints(cfg, q, np.zeros(len(q)), rotation=rotation)
            np.testing.assert_allclose(
                integrate_actions(T_rot[0], a, rotation), T_rot, atol=1e-9, err_msg=cfg.name
            )


def test_gripper_action_defaults_to_the_opening_reached_next_step(panda: RobotConfig) -> None:
    q = np.tile(SEEDS["panda_erd"], (4, 1))
    gq = np.array([[0.04, 0.04], [0.03, 0.03], [0.01, 0.01], [0.0, 0.0]])  # both fingers
    a = actions_from_joints(panda, q, gq)
    np.testing.assert_allclose(a[:, 6], [0.75, 0.25, 0.0])
    np.testing.assert_allclose(a[:, :6], 0.0, atol=1e-12)
    s = state_from_joints(panda, q, gq)
    np.testing.assert_allclose(s[:, 7], [0.08, 0.06, 0.02, 0.0], atol=1e-7)


def test_batched_joint_input(panda: RobotConfig) -> None:
    rng = np.random.default_rng(0)
    lim = np.array(panda.joint_limits)
    q = rng.uniform(lim[:, 0], lim[:, 1], size=(3, 5, 7))
    g = rng.uniform(0, 0.04, size=(3, 5))
    s = state_from_joints(panda, q, g)
    a = actions_from_joints(panda, q, g)
    assert s.shape == (3, 5, 8) and a.shape == (3, 4, 7)
    s2, a2 = states_and_actions_from_joints(panda, q, g)
    np.testing.assert_array_equal(s2, s)
    np.testing.assert_array_equal(a2, a)
    np.testing.assert_allclose(s[2], state_from_joints(panda, q[2], g[2]))
    np.testing.assert_allclose(a[1], actions_from_joints(panda, q[1], g[1]))


def test_joint_input_errors(panda: RobotConfig) -> None:
    q = np.tile(SEEDS["panda_erd"], (4, 1))
    with pytest.raises(RecordingError, match=r"q: expected shape \(\.\.\., 7\), found \(4, 6\)"):
        state_from_joints(panda, q[:, :6], np.zeros(4))
    with pytest.raises(
        RecordingError, match=r"gripper_qpos: expected shape \(4,\) or \(4, 2\) .*found \(3,\)"
    ):
        state_from_joints(panda, q, np.zeros(3))
    bad = q.copy()
    bad[2, 3] = np.inf
    with pytest.raises(
        RecordingError, match=r"q: expected finite numbers, found inf at index \(2, 3\)"
    ):
        actions_from_joints(panda, bad, np.zeros(4))


def test_robot_without_gripper(panda: RobotConfig) -> None:
    import dataclasses

    from xembody.robots import GripperConfig

    bare = dataclasses.replace(panda, name="bare", gripper=GripperConfig(type="none"))
    q = np.tile(SEEDS["panda_erd"], (4, 1))
    s, a = states_and_actions_from_joints(bare, q, np.zeros((4, 0)))
    np.testing.assert_array_equal(s[:, 7], 0.0)
    np.testing.assert_array_equal(a[:, 6], 0.0)
    np.testing.assert_allclose(s[:, :7], state_from_joints(panda, q, np.zeros(4))[:, :7])
