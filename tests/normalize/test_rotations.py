"""Rotation conversions against scipy and as exact inverse pairs."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial.transform import Rotation

from normalize.normalize_helpers import rotations
from xembody.normalize import (
    canonical_quat_xyzw,
    matrix_to_rotvec,
    matrix_to_rpy,
    quat_slerp,
    quat_to_rpy,
    rotvec_to_matrix,
    rotvec_to_quat,
    rpy_to_matrix,
)
from xembody.robots import quat_xyzw_to_matrix

RNG = np.random.default_rng(7)
SCIPY = Rotation.random(5000, random_state=3)


def test_rpy_is_extrinsic_xyz_like_scipy() -> None:
    R = SCIPY.as_matrix()
    np.testing.assert_allclose(matrix_to_rpy(R), SCIPY.as_euler("xyz"), atol=1e-12)
    np.testing.assert_allclose(rpy_to_matrix(SCIPY.as_euler("xyz")), R, atol=1e-12)
    np.testing.assert_allclose(quat_to_rpy(SCIPY.as_quat()), SCIPY.as_euler("xyz"), atol=1e-12)


def test_roll_then_pitch_composition_matches_scipy() -> None:
    roll, pitch = 0.3, -0.7
    Rx = Rotation.from_euler("x", roll).as_matrix()
    Ry = Rotation.from_euler("y", pitch).as_matrix()
    composed = Ry @ Rx  # roll about fixed x first, then pitch about fixed y
    np.testing.assert_allclose(matrix_to_rpy(composed), [roll, pitch, 0.0], atol=1e-12)
    np.testing.assert_allclose(
        rpy_to_matrix(np.array([roll, pitch, 0.0])),
        Rotation.from_euler("xyz", [roll, pitch, 0.0]).as_matrix(),
        atol=1e-12,
    )


def test_rotvec_matches_scipy() -> None:
    np.testing.assert_allclose(matrix_to_rotvec(SCIPY.as_matrix()), SCIPY.as_rotvec(), atol=1e-12)
    np.testing.assert_allclose(rotvec_to_matrix(SCIPY.as_rotvec()), SCIPY.as_matrix(), atol=1e-12)
    q = rotvec_to_quat(SCIPY.as_rotvec())
    np.testing.assert_allclose(quat_xyzw_to_matrix(q), SCIPY.as_matrix(), atol=1e-12)
    assert np.all(q[:, 3] >= 0)


@settings(max_examples=60, deadline=None)
@given(rotations(16))
def test_rpy_and_rotvec_round_trip(R: np.ndarray) -> None:
    np.testing.assert_allclose(rpy_to_matrix(matrix_to_rpy(R)), R, atol=1e-12)
    np.testing.assert_allclose(rotvec_to_matrix(matrix_to_rotvec(R)), R, atol=1e-12)
    rpy = matrix_to_rpy(R)
    assert np.all(np.abs(rpy) <= np.pi + 1e-12) and np.all(np.abs(rpy[:, 1]) <= np.pi / 2 + 1e-12)
    assert np.all(np.linalg.norm(matrix_to_rotvec(R), axis=-1) <= np.pi + 1e-12)


@settings(max_examples=40, deadline=None)
@given(
    hnp.arrays(np.float64, (8,), elements=st.floats(-np.pi, np.pi)),
    st.sampled_from([np.pi / 2, -np.pi / 2]),
    st.floats(-1e-6, 1e-6),
)
def test_gimbal_lock_reconstruction(angles: np.ndarray, lock: float, off: float) -> None:
    """scipy treats pitch within 1e-7 rad of +-pi/2 as gimbal lock (yaw := 0): the rotation is then
    reproduced to 2 |pitch - lock| (<= 2e-7 rad), exactly outside that band and at the lock."""
    rpy = np.stack([angles, np.full(8, lock + off), angles[::-1]], axis=-1)
    R = rpy_to_matrix(rpy)
    back = rpy_to_matrix(matrix_to_rpy(R))
    err = Rotation.from_matrix(np.swapaxes(back, -1, -2) @ R).magnitude()
    bound = 1e-12 if abs(off) > 1.01e-7 else 2.0 * abs(off) * (1 + 1e-6) + 1e-12
    assert np.all(err <= bound), (off, err.max())
    assert np.all(np.abs(matrix_to_rpy(R)[:, 1]) <= np.pi / 2 + 1e-12)


def test_rpy_and_axis_angle_agree_to_first_order() -> None:
    for scale in (1e-2, 1e-3, 1e-4):
        v = RNG.normal(size=(200, 3)) * scale
        R = rotvec_to_matrix(v)
        diff = np.abs(matrix_to_rpy(R) - v).max()
        assert diff <= scale**2 * 10, (scale, diff)  # second order
        assert diff > 0 or scale < 1e-3


def test_tiny_and_near_pi_rotations() -> None:
    v = RNG.normal(size=(100, 3)) * 1e-10
    np.testing.assert_allclose(matrix_to_rotvec(rotvec_to_matrix(v)), v, rtol=1e-6, atol=1e-20)
    axis = RNG.normal(size=(100, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    v = axis * (np.pi - 1e-9)
    R = rotvec_to_matrix(v)
    np.testing.assert_allclose(rotvec_to_matrix(matrix_to_rotvec(R)), R, atol=1e-12)


def test_slerp_matches_scipy_and_is_canonical() -> None:
    from scipy.spatial.transform import Slerp

    r = Rotation.random(2, random_state=5)
    t = np.linspace(0, 1, 11)
    ref = Slerp([0.0, 1.0], r)(t).as_quat()
    ours = quat_slerp(np.tile(r.as_quat()[0], (11, 1)), np.tile(r.as_quat()[1], (11, 1)), t)
    np.testing.assert_allclose(quat_xyzw_to_matrix(ours), quat_xyzw_to_matrix(ref), atol=1e-12)
    assert np.all(ours[:, 3] >= 0)
    np.testing.assert_allclose(np.linalg.norm(ours, axis=-1), 1.0, atol=1e-12)
    # opposite-sign inputs are the same rotation: slerp takes the short way (no flip midway)
    q = r.as_quat()[0]
    same = quat_slerp(q[None], -q[None], np.array([0.5]))
    np.testing.assert_allclose(quat_xyzw_to_matrix(same)[0], r[0].as_matrix(), atol=1e-12)


def test_canonical_quat_sign_and_norm() -> None:
    q = RNG.normal(size=(1000, 4)) * 3
    c = canonical_quat_xyzw(q)
    assert np.all(c[:, 3] >= 0)
    np.testing.assert_allclose(np.linalg.norm(c, axis=-1), 1.0, atol=1e-15)
    np.testing.assert_allclose(
        quat_xyzw_to_matrix(c),
        quat_xyzw_to_matrix(q / np.linalg.norm(q, axis=-1, keepdims=True)),
        atol=1e-12,
    )
