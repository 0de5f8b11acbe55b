"""Scripted experts' closing rule, without a simulator (README "What it found")."""

from __future__ import annotations

import numpy as np

import xembody.envs as xe

DOWN_XYZW = np.array([1.0, 0.0, 0.0, 0.0])  # gripper down: 180 degrees about x


def _obs(tcp: np.ndarray, cube: np.ndarray, width: float = 0.08) -> dict[str, np.ndarray]:
    state = np.concatenate([tcp, DOWN_XYZW, [width]]).astype(np.float32)
    objects = np.concatenate([cube, [0.0, 0.0, 0.0, 1.0]]).astype(np.float32)
    return {"state": state, "object_state": objects}


def test_lift_expert_approaches_the_grasp_at_a_minimum_speed_and_never_overshoots() -> None:
    """The final approach keeps 3 mm per step until its goal (5 mm above the cube centre),
    instead of slowing proportionally to ~1.5 mm per step where the close comes."""
    cube = np.array([0.56, 0.0, -0.082])
    expert = xe.make_expert("Lift", seed=0)
    expert.reset()

    def descend(height_m: float) -> np.ndarray:
        expert.ep.phase, expert.ep.count = 1, 0  # descending, open
        return expert.act(_obs(cube + np.array([0.0, 0.0, height_m]), cube))

    far = descend(0.035)  # 30 mm to go: the approach's cap
    assert far[6] > 0.5
    np.testing.assert_allclose(far[2], -expert.approach_speed, atol=1e-6)
    for height in (0.012, 0.010):  # 7 and 5 mm to go: proportional would be 2.1 and 1.5 mm
        np.testing.assert_allclose(descend(height)[2], -expert.min_approach_speed, atol=1e-6)
    np.testing.assert_allclose(descend(0.006)[2], -0.001 / 0.05, atol=1e-6)  # 1 mm left: 1 mm


def test_lift_expert_holds_its_position_while_closing() -> None:
    """While the fingers close, the expert holds where the closing started: a cube pressed
    into the table must not pull the arm down after it (the feedback loop that taught the
    pooled policy to dive on the Robotiq arms)."""
    cube = np.array([0.56, 0.0, -0.082])
    tcp = cube + np.array([0.0, 0.0, 0.005])
    expert = xe.make_expert("Lift", seed=0)
    expert.reset()
    expert.ep.phase = 2  # closing, at the grasp pose
    first = expert.act(_obs(tcp, cube))
    assert first[6] < 0.5  # closing
    sunk = expert.act(_obs(tcp, cube - np.array([0.0, 0.0, 0.004]), width=0.04))
    assert sunk[6] < 0.5
    np.testing.assert_allclose(sunk[:3], first[:3], atol=1e-6)
    # and a held pose that drifted down is brought back up, not followed
    low = expert.act(_obs(tcp - np.array([0.0, 0.0, 0.003]), cube - np.array([0.0, 0.0, 0.004])))
    assert low[2] > 0


def test_lift_expert_lifts_when_the_fingers_settle_not_after_a_fixed_count() -> None:
    cube = np.array([0.56, 0.0, -0.082])
    tcp = cube + np.array([0.0, 0.0, 0.005])
    expert = xe.make_expert("Lift", seed=0)
    expert.reset()
    expert.ep.phase = 2
    widths = [0.080, 0.075, 0.068, 0.056, 0.042, 0.0409, 0.0395, 0.0387, 0.0382]  # closing
    for w in widths:
        expert.act(_obs(tcp, cube, width=w))
        assert expert.ep.phase == 2, f"lifted at {w * 1000:.1f} mm while the fingers still close"
    expert.act(_obs(tcp, cube, width=0.0381))  # settled: moved 0.1 mm
    assert expert.ep.phase == 3
    lift = expert.act(_obs(tcp, cube, width=0.0381))
    assert lift[2] > 0 and lift[6] < 0.5  # up, still closed


def test_lift_expert_waits_at_most_max_close_steps() -> None:
    cube = np.array([0.56, 0.0, -0.082])
    expert = xe.make_expert("Lift", seed=0)
    expert.reset()
    expert.ep.phase = 2
    for k in range(expert.max_close_steps + 1):  # a width that never settles (1 mm per step)
        expert.act(_obs(cube + np.array([0.0, 0.0, 0.005]), cube, width=0.08 - 0.001 * k))
    assert expert.ep.phase == 3
