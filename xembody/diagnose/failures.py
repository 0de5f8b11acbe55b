"""Classify a closed-loop rollout by the phase in which it failed.

From what the rollout observed: the TCP position ``state[:, :3]`` and the first task object's
position ``object_state[:, :3]`` at every observation (``T + 1``: the reset and each step), and
the policy's actions ``(T, 7)`` (``action[t]`` chosen at observation ``t``). In order:

1. ``success``: the environment reported success;
2. the object rose more than ``lift_m`` above its start height at some step (it was grasped):
   ``grasped_dropped`` if it then fell back (its final rise is ``lift_m`` or less) or left the
   hand (the final TCP-object distance exceeds the one at the first lift by ``left_hand_m``),
   else ``timed_out`` (held to the end, never a success);
3. the TCP never came within ``reach_m`` of the object: ``never_reached``;
4. the commanded opening was never below ``close_below`` while within ``reach_m``:
   ``reached_no_close``;
5. with the finger gaps ``width`` given: still commanded closed at the end, the fingers stopped
   wider than ``held_width_m`` (something is between them) and the TCP within ``reach_m`` of the
   object: it was held to the end but never lifted ``lift_m``, ``timed_out``;
6. otherwise (closed near the object, the object never rose): ``closed_missed``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from xembody.errors import ConfigError, DatasetError

FAILURES = ("never_reached", "reached_no_close", "closed_missed", "grasped_dropped", "timed_out")
OUTCOMES = ("success", *FAILURES)
#: short column names for tables
SHORT = {
    "success": "success",
    "never_reached": "not reached",
    "reached_no_close": "no close",
    "closed_missed": "missed",
    "grasped_dropped": "dropped",
    "timed_out": "timed out",
}


@dataclass(frozen=True)
class Thresholds:
    reach_m: float = 0.02
    close_below: float = 0.5
    lift_m: float = 0.01
    left_hand_m: float = 0.02
    #: fingers commanded closed that stop wider than this hold something
    held_width_m: float = 0.005


@dataclass(frozen=True)
class RolloutPhases:
    """What one rollout did, and its outcome (one of :data:`OUTCOMES`)."""

    outcome: str
    steps: int
    min_distance_mm: float  # closest TCP-object distance
    closed_near: bool  # a close command while within reach
    max_rise_mm: float  # highest object rise above its start height
    final_rise_mm: float


def classify_rollout(
    tcp: np.ndarray,
    object_pos: np.ndarray,
    actions: np.ndarray,
    success: bool,
    thresholds: Thresholds | None = None,
    width: np.ndarray | None = None,
) -> RolloutPhases:
    """Classify one rollout (see the module docstring); ``tcp`` and ``object_pos`` ``(T + 1, 3)``
    (or ``(T, 3)``), ``actions`` ``(T, 7)``."""
    th = thresholds or Thresholds()
    tcp = np.asarray(tcp, dtype=np.float64).reshape(-1, 3)
    obj = np.asarray(object_pos, dtype=np.float64).reshape(-1, 3)
    act = np.asarray(actions, dtype=np.float64).reshape(-1, 7)
    if len(tcp) != len(obj) or len(act) > len(tcp) or len(tcp) == 0:
        raise DatasetError(
            f"expected tcp and object positions of equal length >= the actions' and > 0, found "
            f"{len(tcp)}, {len(obj)}, {len(act)}"
        )
    dist = np.linalg.norm(tcp - obj, axis=1)
    rise = obj[:, 2] - obj[0, 2]
    near = dist[: len(act)] <= th.reach_m
    closed_near = bool(np.any(near & (act[:, 6] < th.close_below)))
    lifted = np.flatnonzero(rise > th.lift_m)
    if success:
        outcome = "success"
    elif lifted.size:
        fell = rise[-1] <= th.lift_m
        left = dist[-1] > dist[lifted[0]] + th.left_hand_m
        outcome = "grasped_dropped" if fell or left else "timed_out"
    elif dist.min() > th.reach_m:
        outcome = "never_reached"
    elif not closed_near:
        outcome = "reached_no_close"
    elif (
        width is not None
        and act[-1, 6] < th.close_below
        and float(np.asarray(width, dtype=np.float64).reshape(-1)[-1]) > th.held_width_m
        and dist[-1] <= th.reach_m
    ):
        outcome = "timed_out"  # held to the end, never lifted lift_m
    else:
        outcome = "closed_missed"
    return RolloutPhases(
        outcome=outcome,
        steps=len(act),
        min_distance_mm=1000.0 * float(dist.min()),
        closed_near=closed_near,
        max_rise_mm=1000.0 * float(rise.max()),
        final_rise_mm=1000.0 * float(rise[-1]),
    )


def count_outcomes(outcomes: Iterable[str]) -> dict[str, int]:
    """``{outcome: count}`` over :data:`OUTCOMES` (every key present, in that order)."""
    counts = dict.fromkeys(OUTCOMES, 0)
    for o in outcomes:
        if o not in counts:
            raise ConfigError(f"outcome: expected one of {OUTCOMES}, found {o!r}")
        counts[o] += 1
    return counts


__all__ = [
    "FAILURES",
    "OUTCOMES",
    "SHORT",
    "RolloutPhases",
    "Thresholds",
    "classify_rollout",
    "count_outcomes",
]
