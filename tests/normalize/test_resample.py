"""Resampling to a fixed rate: linear positions, slerp rotations, held gripper, refusals."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from xembody.errors import ConfigError, RecordingError
from xembody.normalize import Trajectory, resample, resample_trajectory
from xembody.robots import quat_xyzw_to_matrix

RNG = np.random.default_rng(11)


def random_trajectory(n: int = 60) -> Trajectory:
    t = np.cumsum(RNG.uniform(0.01, 0.09, n))
    return Trajectory(
        timestamps=t,
        positions=RNG.normal(size=(n, 3)),
        quats_xyzw=Rotation.random(n, random_state=2).as_quat(),
        gripper=RNG.uniform(0, 1, n),
        joint_positions=RNG.normal(size=(n, 7)),
    )


def test_positions_linear_rotations_slerp_gripper_hold() -> None:
    tr = random_trajectory()
    out = resample_trajectory(tr, 20.0)
    t = tr.timestamps
    np.testing.assert_allclose(np.diff(out.timestamps), 0.05, atol=1e-12)
    assert out.timestamps[0] == t[0] and out.timestamps[-1] <= t[-1] < out.timestamps[-1] + 0.05
    for d in range(3):
        np.testing.assert_allclose(
            out.positions[:, d], np.interp(out.timestamps, t, tr.positions[:, d]), atol=1e-12
        )
    assert tr.joint_positions is not None and out.joint_positions is not None
    np.testing.assert_allclose(
        out.joint_positions[:, 4],
        np.interp(out.timestamps, t, tr.joint_positions[:, 4]),
        atol=1e-12,
    )
    ref = Slerp(t, Rotation.from_quat(tr.quats_xyzw))(out.timestamps).as_matrix()
    np.testing.assert_allclose(quat_xyzw_to_matrix(out.quats_xyzw), ref, atol=1e-12)
    assert np.all(out.quats_xyzw[:, 3] >= 0)
    held = tr.gripper[np.searchsorted(t, out.timestamps, side="right") - 1]
    np.testing.assert_array_equal(out.gripper, held)


def test_nearest_gripper_and_identity_at_native_rate() -> None:
    t = np.arange(10) * 0.05
    q = Rotation.random(10, random_state=4).as_quat()
    g = np.arange(10.0)
    same = resample(t, np.arange(30.0).reshape(10, 3), q, g, 20.0)
    np.testing.assert_allclose(same.timestamps, t, atol=1e-15)
    np.testing.assert_allclose(same.positions, np.arange(30.0).reshape(10, 3), atol=1e-12)
    np.testing.assert_array_equal(same.gripper, g)
    up = resample(t, np.zeros((10, 3)), q, g, 60.0, gripper_mode="nearest")
    # new times 0, 1/60, 2/60, 3/60: nearest samples 0, 0, 1, 1
    np.testing.assert_array_equal(up.gripper[:4], [0, 0, 1, 1])
    down = resample(t, np.zeros((10, 3)), q, g, 10.0)
    np.testing.assert_array_equal(down.gripper, [0, 2, 4, 6, 8])


def test_refuses_non_monotonic_and_duplicate_timestamps() -> None:
    q = np.tile([0.0, 0.0, 0.0, 1.0], (4, 1))
    with pytest.raises(
        RecordingError,
        match=r"timestamps: not increasing at index 2: 0.05 < 0.1 at index 1; expected strictly increasing times",
    ):
        resample(np.array([0.0, 0.1, 0.05, 0.2]), np.zeros((4, 3)), q, np.zeros(4), 20)
    with pytest.raises(
        RecordingError, match=r"timestamps: duplicate timestamp 0.1 at index 2 \(same as index 1\)"
    ):
        resample(np.array([0.0, 0.1, 0.1, 0.2]), np.zeros((4, 3)), q, np.zeros(4), 20)
    with pytest.raises(
        RecordingError, match=r"timestamps: expected finite numbers, found nan at index \(3,\)"
    ):
        resample(np.array([0.0, 0.1, 0.2, np.nan]), np.zeros((4, 3)), q, np.zeros(4), 20)


def test_other_input_errors() -> None:
    t = np.arange(4) * 0.1
    q = np.tile([0.0, 0.0, 0.0, 1.0], (4, 1))
    with pytest.raises(RecordingError, match=r"positions: expected shape \(4, 3\), found \(3, 3\)"):
        resample(t, np.zeros((3, 3)), q, np.zeros(4), 20)
    with pytest.raises(
        RecordingError, match=r"quats_xyzw: expected unit quaternions, found norm 2 at index 0"
    ):
        resample(t, np.zeros((4, 3)), 2 * q, np.zeros(4), 20)
    with pytest.raises(ConfigError, match=r"rate_hz: expected a positive number, found 0"):
        resample(t, np.zeros((4, 3)), q, np.zeros(4), 0)
    with pytest.raises(
        ConfigError, match=r"gripper_mode: expected one of \['hold', 'nearest'\], found 'hodl'"
    ):
        resample(t, np.zeros((4, 3)), q, np.zeros(4), 20, gripper_mode="hodl")
    one = resample(t[:1], np.zeros((1, 3)), q[:1], np.zeros(1), 20)
    assert len(one) == 1
