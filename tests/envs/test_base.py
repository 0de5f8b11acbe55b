"""The env base (``xembody.envs.base.SimArmEnv``): one state path and lossless recorded fields on
every backend (robosuite and gymnasium-robotics)."""

from __future__ import annotations

import numpy as np
import pytest

import xembody.envs as xe
from xembody.envs.base import SimArmEnv
from xembody.normalize.steps import steps_from_joints
from xembody.robots.registry import load_registry


@pytest.mark.parametrize("robot", ["panda", "fetch"])
def test_backends_share_the_state_path_and_record_losslessly(robot: str) -> None:
    env = xe.make("Lift", robot, obs_mode="lowdim", start="native")
    inner = env.unwrapped
    assert isinstance(inner, SimArmEnv)
    try:
        expert = xe.make_expert("Lift", seed=1)
        expert.reset()
        obs, info = env.reset(seed=1)
        assert info["raw_action"].dtype == np.float64
        assert info["raw_action"].shape == (inner.raw_action_dim,)
        states, joints, grips, commands = [], [], [], []
        for _ in range(25):
            states.append(obs["state"])
            joints.append(inner.joint_state())
            grips.append(inner.gripper_qpos())
            action = np.asarray(expert.act(obs), dtype=np.float32)
            commands.append(float(action[6]))
            obs, _, _, _, info = env.step(action)
            raw = info["raw_action"]
            assert raw.dtype == np.float64 and raw.shape == (inner.raw_action_dim,)
            np.testing.assert_array_equal(
                info["joint_state"], inner.joint_state().astype(np.float32)
            )
        # the accessors are float64 copies: changing them does not touch the simulator
        q = inner.joint_state()
        assert q.dtype == np.float64 and inner.joint_velocities().dtype == np.float64
        q[:] = 123.0
        assert not np.allclose(inner.joint_state(), 123.0)
        qpos, qvel = inner.sim_state()
        assert qpos.dtype == np.float64 and qvel.dtype == np.float64
        np.testing.assert_array_equal(qpos[inner._qpos_idx], inner.joint_state())
        # the dataset's state of the same joints (the builder's own function) is obs["state"]
        stored = steps_from_joints(
            load_registry()[robot], np.stack(joints), np.stack(grips), np.array(commands)
        )
        np.testing.assert_allclose(np.stack(states), stored.state, atol=1e-6)
    finally:
        env.close()
