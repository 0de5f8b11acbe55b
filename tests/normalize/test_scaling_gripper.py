"""Fixed-bound action scaling and the gripper mappings."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from xembody.errors import ConfigError, RecordingError
from xembody.normalize import (
    OUTLIER_THRESHOLD,
    ActionScaler,
    opening_to_qpos,
    opening_to_robosuite_command,
    opening_to_width,
    qpos_to_opening,
    qpos_to_width,
    robosuite_command_to_opening,
    width_to_opening,
    width_to_qpos,
)
from xembody.robots import GripperConfig, RobotConfig

within = hnp.arrays(np.float64, (12, 7), elements=st.floats(-1.0, 1.0))


@settings(max_examples=60, deadline=None)
@given(within)
def test_unscale_then_scale_is_identity_within_bounds(u: np.ndarray) -> None:
    u[:, 6] = np.abs(u[:, 6])  # gripper opening in [0, 1]
    scaler = ActionScaler()
    raw = scaler.unscale(u)
    np.testing.assert_allclose(raw[:, :3], u[:, :3] * 0.05, rtol=1e-15)
    np.testing.assert_allclose(raw[:, 3:6], u[:, 3:6] * 0.5, rtol=1e-15)
    res = scaler.scale(raw)
    np.testing.assert_allclose(res.scaled, u, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(scaler.unscale(res.scaled), raw, rtol=1e-12, atol=1e-15)
    assert res.clipped_count.tolist() == [0] * 7 and res.outlier_count.tolist() == [0] * 7


def test_scale_known_answers_clipping_and_outliers() -> None:
    raw = np.array(
        [
            [0.05, -0.025, 0.0, 0.5, 0.0, -0.25, 1.0],  # exactly the bounds
            [0.06, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],  # 1.2: clipped, no outlier
            [0.0, -0.2, 0.0, 0.0, 1.5, 0.0, 0.5],  # -4 and 3: clipped outliers
        ]
    )
    res = ActionScaler().scale(raw)
    np.testing.assert_allclose(
        res.scaled,
        [[1, -0.5, 0, 1, 0, -0.5, 1], [1, 0, 0, 0, 0, 0, 0], [0, -1, 0, 0, 1, 0, 0.5]],
    )
    assert res.clipped_count.tolist() == [1, 1, 0, 0, 1, 0, 0]
    assert res.outlier_count.tolist() == [0, 1, 0, 0, 1, 0, 0]
    assert OUTLIER_THRESHOLD == 2.0
    assert res.scaled.dtype == np.float64
    assert ActionScaler().scale(raw.astype(np.float32)).scaled.dtype == np.float32


def test_same_physical_motion_is_the_same_number() -> None:
    # 1 cm and 0.1 rad per step -> 0.2 on every robot: bounds are fixed, not data statistics
    res = ActionScaler().scale(np.array([[0.01, 0.01, -0.01, 0.1, -0.1, 0.1, 1.0]]))
    np.testing.assert_allclose(res.scaled, [[0.2, 0.2, -0.2, 0.2, -0.2, 0.2, 1.0]])


def test_scaler_metadata_and_validation() -> None:
    meta = ActionScaler(rotation="axis_angle").metadata()
    assert meta["translation_bound_m"] == 0.05 and meta["rotation_bound_rad"] == 0.5
    assert meta["rotation_encoding_key"] == "axis_angle"
    assert meta["dims"] == ["dx", "dy", "dz", "droll", "dpitch", "dyaw", "gripper"]
    assert meta["scale"] == [0.05, 0.05, 0.05, 0.5, 0.5, 0.5, 1.0]
    with pytest.raises(
        ConfigError, match=r"translation_bound: expected a positive number, found -1.0"
    ):
        ActionScaler(translation_bound=-1)
    with pytest.raises(ConfigError, match=r"rotation: expected one of .*found 'euler'"):
        ActionScaler(rotation="euler")
    with pytest.raises(
        RecordingError, match=r"actions: expected shape \(\.\.\., 7\), found \(3, 6\)"
    ):
        ActionScaler().scale(np.zeros((3, 6)))


def test_robosuite_command_convention() -> None:
    cmd = np.array([-1.0, 1.0, 0.0, -0.5])
    np.testing.assert_allclose(robosuite_command_to_opening(cmd), [1.0, 0.0, 0.5, 0.75])
    np.testing.assert_allclose(opening_to_robosuite_command(np.array([1.0, 0.0, 0.5])), [-1, 1, 0])
    o = np.linspace(0, 1, 11)
    np.testing.assert_allclose(robosuite_command_to_opening(opening_to_robosuite_command(o)), o)


def test_width_and_opening_maps(panda: RobotConfig, ur5: RobotConfig) -> None:
    # panda: qpos of one finger 0..0.04 -> gap 0..0.08; ur5 (made up): 0.8 closed .. 0 open
    np.testing.assert_allclose(
        qpos_to_width(panda.gripper, np.array([0.0, 0.02, 0.04])), [0, 0.04, 0.08]
    )
    np.testing.assert_allclose(
        qpos_to_width(ur5.gripper, np.array([0.8, 0.4, 0.0])), [0, 0.0425, 0.085]
    )
    # clipped to the range
    np.testing.assert_allclose(qpos_to_width(panda.gripper, np.array([-0.01, 0.05])), [0.0, 0.08])
    # opening = gap / 0.08 m on every gripper (docs/conventions.md, "Gripper")
    np.testing.assert_allclose(
        qpos_to_opening(ur5.gripper, np.array([[0.2], [0.6]])), [0.06375 / 0.08, 0.02125 / 0.08]
    )
    # opening 1 asks for 80 mm, clipped to a narrower gripper's range
    narrow = GripperConfig(joint_names=("j",), qpos_open=1.0, width_range=(0.01, 0.06))
    np.testing.assert_allclose(
        opening_to_width(narrow, np.array([1.0, 0.5, 0.0])), [0.06, 0.04, 0.01]
    )
    for g in (panda.gripper, ur5.gripper):
        o = np.linspace(0, 1, 9)
        np.testing.assert_allclose(qpos_to_opening(g, opening_to_qpos(g, o)), o, atol=1e-15)
        w = np.linspace(*g.width_range, 9)
        np.testing.assert_allclose(qpos_to_width(g, width_to_qpos(g, w)), w, atol=1e-15)
        np.testing.assert_allclose(width_to_opening(g, opening_to_width(g, o)), o, atol=1e-15)


def test_gripper_none_and_errors(panda: RobotConfig) -> None:
    none = GripperConfig(type="none")
    np.testing.assert_array_equal(qpos_to_width(none, np.ones(3)), 0.0)
    np.testing.assert_array_equal(width_to_opening(none, np.ones(3)), 0.0)
    np.testing.assert_array_equal(qpos_to_width(none, np.zeros((5, 0))), np.zeros(5))
    with pytest.raises(ConfigError, match=r"gripper.type: 'none' has no joint position"):
        width_to_qpos(none, np.zeros(2))
    with pytest.raises(
        RecordingError, match=r"gripper_qpos: expected shape \(T,\) or \(T, 2\) .*found \(4, 3\)"
    ):
        qpos_to_width(panda.gripper, np.zeros((4, 3)))
    with pytest.raises(RecordingError, match=r"gripper_qpos: expected finite numbers"):
        qpos_to_width(panda.gripper, np.array([0.0, np.nan]))
