"""The alignment report on synthetic episodes with known answers."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from xembody.diagnose.alignment import (
    CLOSED_AFTER,
    alignment_report,
    grasp_step,
    mean_quaternion,
    relative_w1,
    robot_alignment,
    rotation_angle_deg,
    tracking,
)

T = 40
GRASP = 20
Q_DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # 180 deg about x, xyzw


def _episode(
    rng: np.random.Generator,
    *,
    start: np.ndarray,
    obj: np.ndarray,
    grasp_offset: np.ndarray,
    open_w: float,
    closed_w: float,
    gain: float = 1.0,
    lag: int = 0,
    quat: np.ndarray = Q_DOWN,
    obj_sink: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """States ``(T, 8)`` that move by ``gain * action * 0.05`` ``lag`` steps late, then are placed
    so that ``tcp - obj`` at the grasp step equals ``grasp_offset``; actions close at GRASP."""
    action = np.zeros((T, 7))
    action[:, :3] = rng.uniform(-0.5, 0.5, (T, 3))
    action[:, 3:6] = rng.normal(0, 0.1, (T, 3))
    action[:, 6] = np.where(np.arange(T) < GRASP, 1.0, 0.0)
    action[GRASP : GRASP + CLOSED_AFTER, :3] = 0.0  # hold while closing
    action[GRASP + CLOSED_AFTER, 2] = 0.5  # then lift
    delta = np.zeros((T - 1, 3))  # delta[t] = state[t + 1] - state[t]
    for t in range(T - 1):
        if t - lag >= 0:
            delta[t] = gain * 0.05 * action[t - lag, :3]
    pos = np.concatenate([np.zeros((1, 3)), np.cumsum(delta, axis=0)])
    pos += start - pos[0]
    objects = np.tile(obj, (T, 1))
    # move the object so that the grasp offset is as requested without touching the start
    objects[GRASP:] = pos[GRASP] - grasp_offset
    objects[1:GRASP] = pos[GRASP] - grasp_offset
    objects[GRASP + 1 :, 2] -= obj_sink  # pressed into the table while closing
    state = np.zeros((T, 8))
    state[:, :3] = pos
    state[:, 3:7] = quat
    state[:, 7] = np.where(np.arange(T) < GRASP, open_w, closed_w)
    state[GRASP : GRASP + CLOSED_AFTER, 7] = 0.5 * (open_w + closed_w)  # closing
    return state, objects, action


def _robot(seed: int, **kw: Any) -> tuple[list, list, list]:
    rng = np.random.default_rng(seed)
    eps = [_episode(rng, **kw) for _ in range(6)]
    return [e[0] for e in eps], [e[1] for e in eps], [e[2] for e in eps]


def test_grasp_step_is_the_first_close_command() -> None:
    a = np.ones((10, 7))
    a[4:, 6] = 0.2
    a[7, 6] = 1.0
    assert grasp_step(a) == 4
    assert grasp_step(np.ones((5, 7))) is None


def test_tracking_recovers_gain_and_lag() -> None:
    s, _, a = _robot(0, start=np.zeros(3), obj=np.zeros(3), grasp_offset=np.zeros(3),
                     open_w=0.08, closed_w=0.04, gain=0.8, lag=2)  # fmt: skip
    gain, corr, lag = tracking(s, a)
    assert lag == 2
    assert gain == pytest.approx(0.8, abs=1e-9)
    assert corr == pytest.approx(1.0, abs=1e-9)
    _, corr0, lag0 = tracking(s, a, max_lag=0)  # lag 0 only: a worse fit
    assert lag0 == 0 and corr0 < 0.5


def test_mean_quaternion_ignores_the_sign_and_angles_are_exact() -> None:
    q = np.array([[1.0, 0, 0, 0], [-1.0, 0, 0, 0], [1.0, 0, 0, 0]])
    np.testing.assert_allclose(np.abs(mean_quaternion(q)), [1, 0, 0, 0], atol=1e-12)
    half = math.radians(10) / 2  # 10 deg about z after 180 about x
    rz = np.array([0, 0, math.sin(half), math.cos(half)])
    x, y, z, w = rz
    composed = np.array([w, z, -y, -x])  # rz (x) q_down, xyzw
    assert rotation_angle_deg(Q_DOWN, composed) == pytest.approx(10.0, abs=1e-9)
    assert rotation_angle_deg(Q_DOWN, -Q_DOWN) == pytest.approx(0.0, abs=1e-6)


def test_relative_w1_of_a_shift_is_the_shift_over_the_pooled_std() -> None:
    rng = np.random.default_rng(1)
    a = rng.normal(0, 1, (500, 2))
    b = a + np.array([0.5, 0.0])
    w = relative_w1(a, b)
    pooled = np.concatenate([a[:, 0], b[:, 0]]).std()
    assert w[0] == pytest.approx(0.5 / pooled, rel=1e-9)
    assert w[1] == 0.0
    assert relative_w1(np.ones((4, 1)), np.ones((3, 1)))[0] == 0.0  # constant: no NaN


def test_robot_quantities_match_the_construction() -> None:
    start = np.array([0.45, 0.01, 0.10])
    off = np.array([0.004, -0.002, 0.009])
    s, o, a = _robot(2, start=start, obj=np.array([0.56, 0.0, -0.08]), grasp_offset=off,
                     open_w=0.080, closed_w=0.039)  # fmt: skip
    r = robot_alignment("panda", s, o, a)
    assert r.episodes == 6 and r.grasped_episodes == 6
    np.testing.assert_allclose(r.start_tcp_mm, 1000 * start, atol=1e-9)
    np.testing.assert_allclose(r.start_offset_mean_mm, 1000 * (start - [0.56, 0.0, -0.08]),
                               atol=1e-9)  # fmt: skip
    np.testing.assert_allclose(r.start_offset_std_mm, 0.0, atol=1e-9)
    np.testing.assert_allclose(r.grasp_offset_mean_mm, 1000 * off, atol=1e-9)
    assert r.open_gap_mm == pytest.approx(80.0) and r.closed_gap_mm == pytest.approx(39.0)
    # xdemo's action is the achieved motion: tracking needs the recordings' commanded motion
    assert math.isnan(r.gain) and math.isnan(r.correlation)
    assert robot_alignment("panda", s, o, a, tracked=(0.9, 0.95, 1)).gain == 0.9
    assert r.action_mean[6] == pytest.approx(GRASP / T)


def test_report_names_the_largest_misalignment() -> None:
    common: dict[str, Any] = {"obj": np.array([0.56, 0.0, -0.08]), "open_w": 0.080}
    panda = _robot(3, start=np.array([0.45, 0.0, 0.10]), grasp_offset=np.zeros(3),
                   closed_w=0.039, **common)  # fmt: skip
    ur5e = _robot(4, start=np.array([0.452, 0.0, 0.10]),  # 2 mm apart: within 5 mm
                  grasp_offset=np.array([0.003, 0.0, 0.0]), closed_w=0.030,  # 9 mm: x3
                  **common)  # fmt: skip
    report = alignment_report({"panda": panda, "ur5e": ur5e})
    (pair,) = report.pairs
    assert (pair.a, pair.b) == ("panda", "ur5e")
    assert pair.start_mm == pytest.approx(2.0, abs=1e-6)
    assert pair.grasp_offset_mm == pytest.approx(3.0, abs=1e-6)
    assert pair.open_gap_mm == pytest.approx(0.0, abs=1e-9)
    assert pair.closed_gap_mm == pytest.approx(9.0, abs=1e-6)
    top = report.misalignments[0]
    assert top.quantity.startswith("closed gripper gap") and top.excess == pytest.approx(3.0)
    assert report.largest.startswith("largest misalignment: closed gripper gap")
    assert "panda vs ur5e" in report.largest
    text = report.table()
    assert "panda-ur5e" in text and report.largest in text


def test_everything_aligned_says_so() -> None:
    kw: dict[str, Any] = {"start": np.array([0.45, 0.0, 0.1]), "obj": np.array([0.56, 0.0, -0.08]),
          "grasp_offset": np.zeros(3), "open_w": 0.08, "closed_w": 0.04}  # fmt: skip
    report = alignment_report({"a": _robot(5, **kw), "b": _robot(5, **kw)})
    assert report.largest.startswith("no misalignment beyond tolerance")
    assert all(m.excess == 0 for m in report.misalignments)


def test_report_names_an_object_pressed_down_while_closing() -> None:
    common: dict[str, Any] = {"obj": np.array([0.56, 0.0, -0.08]), "open_w": 0.080,
                              "closed_w": 0.039, "grasp_offset": np.zeros(3),
                              "start": np.array([0.45, 0.0, 0.10])}  # fmt: skip
    panda = _robot(3, **common)
    ur5e = _robot(4, obj_sink=0.007, **common)  # the Robotiq press: 7 mm, x3.5 the tolerance
    report = alignment_report({"panda": panda, "ur5e": ur5e})
    (pair,) = report.pairs
    assert pair.close_object_dz_mm == pytest.approx(7.0, abs=1e-6)
    assert pair.close_tcp_dz_mm == pytest.approx(0.0, abs=1e-6)
    assert report.largest.startswith("largest misalignment: object pressed down while closing")
    (r_ur5e,) = [r for r in report.robots if r.robot == "ur5e"]
    assert r_ur5e.close_object_dz_mm == pytest.approx(-7.0, abs=1e-6)


def test_action_w1_has_a_floor_for_dimensions_that_barely_move() -> None:
    rng = np.random.default_rng(2)
    a = rng.normal(0, 0.003, (2000, 1))  # 3 mrad-scale rotation noise
    b = a + 0.001
    assert relative_w1(a, b, floor=0.0)[0] > 0.3  # "0.3 std" of a dimension that barely moves
    assert relative_w1(a, b)[0] == pytest.approx(0.001 / 0.02, rel=0.05)
