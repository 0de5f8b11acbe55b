"""The one joints -> stored steps function (``xembody.normalize.steps``), as build and ingest use it."""

from __future__ import annotations

import numpy as np
import pytest

from xembody.errors import RecordingError
from xembody.normalize import ActionScaler, actions_from_joints, state_from_joints
from xembody.normalize.steps import steps_from_joints
from xembody.robots import RobotConfig


def _episode(cfg: RobotConfig, steps: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lim = np.asarray(cfg.joint_limits)
    s = np.linspace(0.0, 1.0, steps)[:, None]
    q = lim[:, 0] + (lim[:, 1] - lim[:, 0]) * (0.4 + 0.2 * s)
    g = cfg.gripper
    grip = np.repeat(
        (g.qpos_open + (g.qpos_closed - g.qpos_open) * s[:, 0])[:, None], len(g.joint_names), 1
    )
    g_cmd = (s[:, 0] < 0.5).astype(np.float64)
    return q, grip, g_cmd


@pytest.mark.parametrize("rotation", ["rpy", "axis_angle"])
def test_steps_are_state_actions_and_the_padded_last_step(
    panda: RobotConfig, rotation: str
) -> None:
    q, grip, g_cmd = _episode(panda)
    out = steps_from_joints(panda, q, grip, g_cmd, rotation)
    np.testing.assert_array_equal(out.state, state_from_joints(panda, q, grip))
    moves = actions_from_joints(panda, q, grip, gripper_open=g_cmd, rotation=rotation)
    np.testing.assert_array_equal(out.raw[:-1], moves)
    # the last step: zero motion, the last commanded opening
    np.testing.assert_array_equal(out.raw[-1], [0, 0, 0, 0, 0, 0, g_cmd[-1]])
    scaled = ActionScaler(rotation=rotation).scale(out.raw)
    np.testing.assert_array_equal(out.scaled.scaled, scaled.scaled)
    assert out.state.dtype == np.float32 and out.raw.dtype == np.float64
    assert out.state.shape == (len(q), 8) and out.raw.shape == (len(q), 7)


def test_one_step_and_no_gripper_joints(ur5: RobotConfig) -> None:
    q, _, _ = _episode(ur5, steps=1)
    out = steps_from_joints(ur5, q, np.zeros((1, 0)), np.array([0.25]))
    np.testing.assert_array_equal(out.raw, [[0, 0, 0, 0, 0, 0, 0.25]])
    assert out.state.shape == (1, 8)


def test_an_opening_outside_the_unit_interval_is_refused(panda: RobotConfig) -> None:
    q, grip, g_cmd = _episode(panda)
    g_cmd[3] = 1.5
    with pytest.raises(RecordingError, match="gripper_open"):
        steps_from_joints(panda, q, grip, g_cmd)


def test_the_last_action_is_the_motion_to_the_final_pose(panda: RobotConfig) -> None:
    """With the pose the last action reached, every step's action is an executed motion: the
    last row is the motion to it (no zero-motion placeholder), the states are unchanged."""
    q, grip, g_cmd = _episode(panda, steps=13)
    out = steps_from_joints(
        panda, q[:-1], grip[:-1], g_cmd[:-1], final_q=q[-1], final_gripper_qpos=grip[-1]
    )
    moves = actions_from_joints(panda, q, grip, gripper_open=g_cmd)
    np.testing.assert_array_equal(out.raw, moves)
    assert np.abs(out.raw[-1, :6]).max() > 1e-4  # a real motion, not the placeholder
    np.testing.assert_array_equal(out.state, state_from_joints(panda, q[:-1], grip[:-1]))
    assert out.final_state is not None
    np.testing.assert_array_equal(out.final_state, state_from_joints(panda, q, grip)[-1])
    plain = steps_from_joints(panda, q[:-1], grip[:-1], g_cmd[:-1])
    np.testing.assert_array_equal(plain.state, out.state)
    assert plain.final_state is None
