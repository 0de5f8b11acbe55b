"""Gripper hypotheses: which action column commands the gripper, in which mode and polarity.

A gripper command is judged by what the fingers do after it. The *reference* is the opening the
data shows: the finger gap by forward kinematics of the gripper joints of a registered robot
(physical: 1 = open), else a state column that is not position or rotation (its polarity unknown).
For each candidate action column and mode, the implied commanded opening is rebuilt per episode:

- ``absolute``: the column itself;
- ``delta``: its running sum;
- ``toggle``: a level that flips at every non-zero entry.

The residual of a hypothesis is ``(1 - c) / 2`` with ``c`` the correlation between each change of
the rebuilt command and the change of the reference over the next :data:`RESPONSE_STEPS` steps
(the fingers follow a command over a few steps). Polarity is the sign of ``c`` against a
physical reference; against a state column only the relative polarity is known.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from xembody.normalize.conventions import GRIPPER_MODES

#: Steps over which the fingers answer a command (robosuite's grippers travel fully in 10).
RESPONSE_STEPS = 10


@dataclass(frozen=True)
class GripperTest:
    """One (column, mode) hypothesis: ``correlation`` (signed) and its residual for
    each polarity (``open_high`` uses ``+c``)."""

    column: int
    mode: str
    correlation: float

    def residual(self, polarity: str | None) -> float:
        c = abs(self.correlation) if polarity is None else (
            self.correlation if polarity == "open_high" else -self.correlation
        )  # fmt: skip
        return (1.0 - c) / 2.0


def rebuild(values: np.ndarray, mode: str) -> np.ndarray:
    """The commanded level implied by one episode's column ``(T,)`` in ``mode`` (up to scale)."""
    v = np.asarray(values, np.float64)
    if mode == "absolute":
        return v
    if mode == "delta":
        return np.cumsum(v)
    big = np.max(np.abs(v))
    if big == 0:
        return np.zeros_like(v)
    flips = np.cumsum(np.abs(v) > 0.5 * big)
    return (flips % 2).astype(np.float64)


def correlate(
    commands: Sequence[np.ndarray], reference: Sequence[np.ndarray], *, per_episode_sign: bool
) -> float:
    """The correlation of the commands' change over :data:`RESPONSE_STEPS` steps with the
    reference's change over the same steps, a step or two later (best of 0-2).

    Changes over a window, not levels: a running sum of levels would otherwise pass for a delayed
    copy of them. ``per_episode_sign``: a toggle's level has no known sign per episode, so each
    episode's product is taken in absolute value.
    """
    best = 0.0
    W = RESPONSE_STEPS
    for delay in range(3):
        num = sx = sy = 0.0
        for c, r in zip(commands, reference, strict=True):
            n = len(c) - W - delay
            if n < 1:
                continue
            x = c[W : W + n] - c[:n]
            y = r[W + delay : W + delay + n] - r[delay : delay + n]
            prod = float(np.dot(x, y))
            num += abs(prod) if per_episode_sign else prod
            sx += float(np.dot(x, x))
            sy += float(np.dot(y, y))
        if sx > 0 and sy > 0:
            corr = num / float(np.sqrt(sx * sy))
            if abs(corr) > abs(best):
                best = corr
    return best


def gripper_tests(
    action_columns: dict[int, Sequence[np.ndarray]], reference: Sequence[np.ndarray]
) -> list[GripperTest]:
    """Every (column, mode) hypothesis of the candidate ``action_columns`` (per episode) against
    the ``reference`` opening (per episode)."""
    out = []
    for column, series in action_columns.items():
        for mode in GRIPPER_MODES:
            commands = [rebuild(v, mode) for v in series]
            corr = correlate(commands, reference, per_episode_sign=mode == "toggle")
            out.append(GripperTest(column, mode, corr))
    return out


def named_range(lo: float, hi: float) -> str:
    """``[0, 1]``, ``[-1, 1]`` or the numbers."""
    for a, b in ((0.0, 1.0), (-1.0, 1.0)):
        if abs(lo - a) < 1e-6 and abs(hi - b) < 1e-6:
            return f"[{a:g}, {b:g}]"
    return f"[{lo:.6g}, {hi:.6g}]"


__all__ = ["RESPONSE_STEPS", "GripperTest", "correlate", "gripper_tests", "named_range", "rebuild"]
