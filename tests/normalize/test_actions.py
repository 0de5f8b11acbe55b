"""Pose-level 7-D actions: known answers, exact inverse, shapes and errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from normalize.normalize_helpers import pose_trajectories, rotations
from xembody.errors import ConfigError, RecordingError
from xembody.normalize import (
    actions_from_poses,
    integrate_actions,
    rotvec_to_matrix,
    rpy_to_matrix,
    state_from_poses,
)
from xembody.normalize.actions import decode_rotation_delta, encode_rotation_delta
from xembody.normalize.rotations import Q_REF_XYZW

DOWN = np.diag([1.0, -1.0, -1.0])  # gripper pointing down: 180 deg about canonical x


def pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


@settings(max_examples=80, deadline=None)
@given(pose_trajectories(), st.sampled_from(["rpy", "axis_angle"]))
def test_integrate_inverts_actions(T: np.ndarray, rotation: str) -> None:
    g = np.linspace(0.0, 1.0, T.shape[0])
    a = actions_from_poses(T, g, rotation=rotation)
    assert a.shape == (T.shape[0] - 1, 7) and a.dtype == np.float64
    np.testing.assert_allclose(integrate_actions(T[0], a, rotation=rotation), T, atol=1e-9)
    np.testing.assert_array_equal(a[:, 6], g[:-1])


def test_integrate_is_batched_and_long_chains_stay_exact() -> None:
    rng = np.random.default_rng(0)
    n = 1000
    R = Rotation.random(n, random_state=1).as_matrix().reshape(4, 250, 3, 3)
    T = np.tile(np.eye(4), (4, 250, 1, 1))
    T[..., :3, :3], T[..., :3, 3] = R, rng.normal(size=(4, 250, 3))
    for rotation in ("rpy", "axis_angle"):
        a = actions_from_poses(T, np.ones((4, 250)), rotation=rotation)
        assert a.shape == (4, 249, 7)
        np.testing.assert_allclose(integrate_actions(T[:, 0], a, rotation), T, atol=1e-9)
        np.testing.assert_allclose(a[1], actions_from_poses(T[1], np.ones(250), rotation))


def test_pure_translation_known_answer() -> None:
    T = np.stack([pose(DOWN, [0.5, 0.0, 0.2]), pose(DOWN, [0.51, 0.0, 0.2])])
    a = actions_from_poses(T, np.array([1.0]))
    np.testing.assert_allclose(a, [[0.01, 0, 0, 0, 0, 0, 1.0]], atol=1e-15)


def test_pure_yaw_known_answer_in_base_frame() -> None:
    Rz = Rotation.from_euler("z", 0.1).as_matrix()
    T = np.stack([pose(DOWN, [0.5, 0, 0.2]), pose(Rz @ DOWN, [0.5, 0, 0.2])])
    for rotation in ("rpy", "axis_angle"):
        a = actions_from_poses(T, np.array([0.0, 0.0]), rotation)
        np.testing.assert_allclose(a, [[0, 0, 0, 0, 0, 0.1, 0.0]], atol=1e-15)


def test_delta_is_expressed_in_the_base_frame_not_the_tool_frame() -> None:
    # a roll about the base x axis applied to a tool rotated 90 deg about z
    R0 = Rotation.from_euler("z", np.pi / 2).as_matrix()
    R1 = Rotation.from_euler("x", 0.2).as_matrix() @ R0
    a = actions_from_poses(np.stack([pose(R0, np.zeros(3)), pose(R1, np.zeros(3))]), np.ones(2))
    np.testing.assert_allclose(a[0, 3:6], [0.2, 0.0, 0.0], atol=1e-15)


def test_roll_then_pitch_delta_matches_scipy_euler() -> None:
    D = Rotation.from_euler("y", -0.2).as_matrix() @ Rotation.from_euler("x", 0.3).as_matrix()
    a = actions_from_poses(np.stack([pose(DOWN, np.zeros(3)), pose(D @ DOWN, np.zeros(3))]), [1, 1])
    np.testing.assert_allclose(a[0, 3:6], [0.3, -0.2, 0.0], atol=1e-15)
    np.testing.assert_allclose(rpy_to_matrix(a[0, 3:6]), D, atol=1e-15)
    ref = Rotation.from_euler("xyz", [0.3, -0.2, 0.0]).as_matrix()
    np.testing.assert_allclose(D, ref, atol=1e-15)


def test_rpy_and_axis_angle_actions_agree_to_first_order() -> None:
    rng = np.random.default_rng(3)
    steps = rotvec_to_matrix(rng.normal(size=(50, 3)) * 1e-3)
    R = [DOWN]
    for D in steps:
        R.append(D @ R[-1])
    T = np.stack([pose(Ri, np.zeros(3)) for Ri in R])
    a_rpy = actions_from_poses(T, np.ones(51), "rpy")
    a_rv = actions_from_poses(T, np.ones(51), "axis_angle")
    err = np.abs(a_rpy[:, 3:6] - a_rv[:, 3:6]).max()
    assert 0 < err < 1e-5  # O(angle^2) = 1e-6 scale, not identical


def test_single_pose_gives_no_actions_and_gripper_per_action_is_accepted() -> None:
    T = pose(DOWN, np.zeros(3))[None]
    assert actions_from_poses(T, np.array([1.0])).shape == (0, 7)
    assert integrate_actions(T[0], np.zeros((0, 7))).shape == (1, 4, 4)
    T2 = np.stack([T[0], T[0]])
    np.testing.assert_array_equal(actions_from_poses(T2, np.array([0.25]))[:, 6], [0.25])


def test_errors_are_pinned() -> None:
    T = np.tile(np.eye(4), (3, 1, 1))
    with pytest.raises(
        ConfigError,
        match=r"rotation: expected one of \['rpy', 'axis_angle'\], found 'rpyy' \(did you mean 'rpy'\?\)",
    ):
        actions_from_poses(T, np.ones(3), rotation="rpyy")
    with pytest.raises(
        RecordingError, match=r"gripper_open: expected shape \(3,\) .* or \(2,\) .*found \(5,\)"
    ):
        actions_from_poses(T, np.ones(5))
    with pytest.raises(
        RecordingError,
        match=r"gripper_open: expected openings in \[0, 1\] \(1 = open\), found -1.0 at index \(1,\)",
    ):
        actions_from_poses(T, np.array([1.0, -1.0, 0.0]))
    with pytest.raises(
        RecordingError, match=r"T_base_tcp: expected shape \(\.\.\., N, 4, 4\), found \(3, 3, 3\)"
    ):
        actions_from_poses(np.zeros((3, 3, 3)), np.ones(3))
    bad = T.copy()
    bad[1, 0, 3] = np.nan
    with pytest.raises(
        RecordingError, match=r"T_base_tcp: expected finite numbers, found nan at index \(1, 0, 3\)"
    ):
        actions_from_poses(bad, np.ones(3))
    skew = T.copy()
    skew[2, :3, :3] *= 1.01
    with pytest.raises(
        RecordingError,
        match=r"T_base_tcp: expected rigid transforms \(orthonormal rotation, last row \[0, 0, 0, 1\]\), found \|R R\^T - I\| = 0.0201 and last-row error 0 at index \(2,\)",
    ):
        actions_from_poses(skew, np.ones(3))
    mirror = T.copy()
    mirror[1, 2, 2] = -1.0
    with pytest.raises(
        RecordingError,
        match=r"T_base_tcp: expected proper rotations \(determinant \+1\), found a reflection at index \(1,\)",
    ):
        state_from_poses(mirror, np.zeros(3))
    with pytest.raises(
        RecordingError, match=r"actions: expected batch shape \(\) to match T0, found \(2,\)"
    ):
        integrate_actions(np.eye(4), np.zeros((2, 3, 7)))


@settings(max_examples=40, deadline=None)
@given(pose_trajectories())
def test_state_quaternions_are_unit_in_the_working_hemisphere(T: np.ndarray) -> None:
    w = np.linspace(0.0, 0.08, T.shape[0])
    s = state_from_poses(T, w)
    assert s.shape == (T.shape[0], 8) and s.dtype == np.float32
    np.testing.assert_allclose(
        np.linalg.norm(s[:, 3:7].astype(np.float64), axis=-1), 1.0, atol=1e-6
    )
    assert np.all(s[:, 3:7].astype(np.float64) @ Q_REF_XYZW >= 0)  # q . q_ref >= 0
    np.testing.assert_allclose(s[:, :3], T[:, :3, 3], atol=1e-6)
    np.testing.assert_allclose(s[:, 7], w, atol=1e-7)


def test_state_of_a_downward_gripper() -> None:
    s = state_from_poses(pose(DOWN, [0.5, -0.1, 0.2])[None], np.array([0.04]))
    np.testing.assert_allclose(s[0], [0.5, -0.1, 0.2, 1.0, 0.0, 0.0, 0.0, 0.04], atol=1e-7)
    with pytest.raises(
        RecordingError, match=r"gripper_width: expected shape \(1,\) \(one per pose\), found \(2,\)"
    ):
        state_from_poses(pose(DOWN, np.zeros(3))[None], np.zeros(2))


def test_state_is_continuous_at_gripper_down_and_actions_ignore_the_sign() -> None:
    """The hemisphere rule (docs/conventions.md, "8-D state"): +-0.1 mrad about x around the
    gripper-down pose keeps the stored quaternion's sign (the old ``qw >= 0`` rule flipped it)."""
    tilt = np.array([1e-4, -1e-4])  # +-0.1 mrad about x
    R = np.stack([rotvec_to_matrix(np.array([t, 0.0, 0.0])) @ DOWN for t in tilt])
    T = np.stack([pose(Ri, np.zeros(3)) for Ri in R])
    s = state_from_poses(T, np.zeros(2))
    assert np.all(s[:, 3] > 0.999)  # both near q_ref = (1, 0, 0, 0)
    assert np.linalg.norm(s[1, 3:7] - s[0, 3:7]) < 2e-4  # no jump
    a = actions_from_poses(T, np.ones(2), "axis_angle")
    np.testing.assert_allclose(a[0, 3:6], [-2e-4, 0.0, 0.0], atol=1e-12)
    # the matrix-level encoding (no quaternion, no sign) gives the same numbers
    delta = encode_rotation_delta(R[1] @ R[0].T, "axis_angle")
    np.testing.assert_allclose(delta, a[0, 3:6], atol=1e-15)


@settings(max_examples=30, deadline=None)
@given(pose_trajectories(), st.sampled_from(["rpy", "axis_angle"]))
def test_combined_path_equals_separate_functions(T: np.ndarray, rotation: str) -> None:
    from xembody.normalize import relative_rotations, states_and_actions_from_poses

    w = np.linspace(0.0, 0.08, T.shape[0])
    g = np.linspace(1.0, 0.0, T.shape[0])
    s, a = states_and_actions_from_poses(T, w, g, rotation)
    np.testing.assert_array_equal(s, state_from_poses(T, w))
    np.testing.assert_array_equal(a, actions_from_poses(T, g, rotation))
    # the quaternion product is the matrix delta R[t+1] R[t]^T
    decode = rpy_to_matrix if rotation == "rpy" else rotvec_to_matrix
    np.testing.assert_allclose(decode(a[:, 3:6]), relative_rotations(T[:, :3, :3]), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(rotations(16), st.sampled_from(["rpy", "axis_angle"]))
def test_rotation_delta_encoding_is_inverted_by_decoding(R: np.ndarray, rotation: str) -> None:
    angles = encode_rotation_delta(R, rotation)
    assert angles.shape == (16, 3)
    np.testing.assert_allclose(decode_rotation_delta(angles, rotation), R, atol=1e-12)
    with pytest.raises(ConfigError, match=r"rotation"):
        encode_rotation_delta(R, "quaternion")


def test_tracker_applies_actions_with_the_convention_that_computes_them() -> None:
    """Actions computed from a pose trajectory, fed to the envs' target tracker, re-trace it."""
    from xembody.envs.control import TargetPoseTracker
    from xembody.normalize.scaling import ROTATION_BOUND_RAD, TRANSLATION_BOUND_M

    rng = np.random.default_rng(11)
    n = 60
    steps = rotvec_to_matrix(rng.normal(size=(n - 1, 3)) * 0.15)  # up to ~0.4 rad per step
    R = [Rotation.random(random_state=4).as_matrix()]
    for D in steps:
        R.append(D @ R[-1])
    p = np.cumsum(rng.uniform(-0.02, 0.02, size=(n, 3)), axis=0)
    T = np.stack([pose(Ri, pi) for Ri, pi in zip(R, p, strict=True)])
    raw = actions_from_poses(T, np.ones(n))
    bounds = np.array([TRANSLATION_BOUND_M] * 3 + [ROTATION_BOUND_RAD] * 3 + [1.0])
    tracker = TargetPoseTracker()
    tracker.reset(T[0])
    targets = [T[0]]
    for a in raw / bounds:
        targets.append(tracker.update(a, targets[-1]))
    np.testing.assert_allclose(np.stack(targets), T, atol=1e-9)
