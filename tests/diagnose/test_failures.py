"""Each rollout outcome from synthetic trajectories built to show exactly that phase."""

from __future__ import annotations

import numpy as np
import pytest

from xembody.diagnose.failures import OUTCOMES, classify_rollout, count_outcomes
from xembody.errors import ConfigError, DatasetError

T = 30
OBJ = np.array([0.56, 0.0, -0.08])


def _rollout(
    *, reach: float, close_at: int | None, lift: float = 0.0, drop_at: int | None = None,
    leave_at: int | None = None, reopen_at: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """The TCP approaches the object to ``reach`` m by step 10; the gripper closes at
    ``close_at``; from step 20 the object (and the TCP) rise by ``lift``; the object falls back
    at ``drop_at`` or is left behind by the TCP at ``leave_at``; ``reopen_at`` opens again."""
    s = np.minimum(np.arange(T + 1) / 10, 1.0)[:, None]
    start = OBJ + np.array([-0.1, 0.0, 0.2])
    tcp = start + s * (OBJ + np.array([0.0, 0.0, reach]) - start)
    obj = np.tile(OBJ, (T + 1, 1))
    up = np.clip((np.arange(T + 1) - 20) / 5, 0, 1) * lift
    obj[:, 2] += up
    tcp[:, 2] += up
    if drop_at is not None:
        obj[drop_at:, 2] = OBJ[2]
    if leave_at is not None:
        tcp[leave_at:, 0] += 0.1
    act = np.zeros((T, 7))
    act[:, 6] = 1.0
    if close_at is not None:
        act[close_at:reopen_at, 6] = 0.0
    return tcp, obj, act


@pytest.mark.parametrize(
    ("kwargs", "success", "expected"),
    [
        ({"reach": 0.005, "close_at": 12, "lift": 0.05}, True, "success"),
        ({"reach": 0.03, "close_at": 12}, False, "never_reached"),
        ({"reach": 0.01, "close_at": None}, False, "reached_no_close"),
        # closed only while still far away, open again before reaching
        ({"reach": 0.01, "close_at": 3, "reopen_at": 6}, False, "reached_no_close"),
        ({"reach": 0.01, "close_at": 12}, False, "closed_missed"),
        ({"reach": 0.01, "close_at": 12, "lift": 0.03, "drop_at": 27}, False, "grasped_dropped"),
        ({"reach": 0.01, "close_at": 12, "lift": 0.03, "leave_at": 27}, False, "grasped_dropped"),
        ({"reach": 0.01, "close_at": 12, "lift": 0.03}, False, "timed_out"),
        ({"reach": 0.01, "close_at": 12, "lift": 0.008}, False, "closed_missed"),  # < 1 cm
    ],
)
def test_outcome(kwargs: dict, success: bool, expected: str) -> None:
    phases = classify_rollout(*_rollout(**kwargs), success=success)
    assert phases.outcome == expected, phases
    assert phases.steps == T


def test_measured_quantities() -> None:
    phases = classify_rollout(*_rollout(reach=0.01, close_at=12, lift=0.03), success=False)
    assert phases.min_distance_mm == pytest.approx(10.0)
    assert phases.max_rise_mm == pytest.approx(30.0) and phases.final_rise_mm == pytest.approx(30)
    assert phases.closed_near


def test_counts_have_every_outcome_and_reject_unknown_ones() -> None:
    counts = count_outcomes(["success", "timed_out", "success"])
    assert list(counts) == list(OUTCOMES)
    assert counts["success"] == 2 and counts["timed_out"] == 1 and sum(counts.values()) == 3
    with pytest.raises(ConfigError, match="bogus"):
        count_outcomes(["bogus"])


def test_mismatched_lengths_are_rejected() -> None:
    with pytest.raises(DatasetError, match="equal length"):
        classify_rollout(np.zeros((5, 3)), np.zeros((4, 3)), np.zeros((4, 7)), False)


def test_a_cube_held_to_the_end_but_not_lifted_is_timed_out_not_missed() -> None:
    """With the finger gaps: closed on the object (fingers stopped at 39 mm), the TCP still at it,
    the cube risen only 8 mm (under lift_m): held, never lifted. Fingers closed on nothing (0 mm)
    stay "closed and missed"."""
    tcp, obj, act = _rollout(reach=0.01, close_at=12, lift=0.008)
    held = np.full(T + 1, 0.039)
    assert classify_rollout(tcp, obj, act, success=False, width=held).outcome == "timed_out"
    empty = np.where(np.arange(T + 1) < 14, 0.08, 0.0)
    assert classify_rollout(tcp, obj, act, success=False, width=empty).outcome == "closed_missed"
    # open again at the end: not held
    tcp, obj, act = _rollout(reach=0.01, close_at=12, reopen_at=25)
    assert classify_rollout(tcp, obj, act, success=False, width=held).outcome == "closed_missed"
