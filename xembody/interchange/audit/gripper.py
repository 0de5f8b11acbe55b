"""Gripper hypotheses: which action column commands the gripper, in which mode and polarity.

A gripper command is judged by what the fingers do after it. The *reference* is the opening the
data shows: the finger gap by forward kinematics of the gripper joints of a registered robot
(physical: 1 = open), else a state column that is not position or rotation (its polarity unknown).
For each candidate action column and mode, the implied commanded opening is rebuilt per episode:

- ``absolute``: the column itself;
- ``delta``: its running sum;
- ``toggle``: a level that flips at every non-zero entry.

The residual of a hypothesis is the share of the fingers' response that goes against it: every
change of the rebuilt command is compared with the reference's change over the next
:data:`FIRST_RESPONSE` steps (:func:`against`). With the right column, mode and polarity the
fingers always move the commanded way; a wrong mode turns each command change into changes of both
signs (a spike up and back down, a staircase that only rises), of which half go against.
Polarity is judged against a physical reference; against a state column only the relative
polarity is known. Which state column is the gripper, without a physical reference, is judged
by :func:`follows`: the gripper's whole motion answers the command.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from xembody.normalize.conventions import GRIPPER_MODES

#: Steps within which the fingers start to answer a command (the polarity test looks no further).
FIRST_RESPONSE = 3


@dataclass(frozen=True)
class GripperTest:
    """One (column, mode) hypothesis and its residual for each polarity (:func:`against`)."""

    column: int
    mode: str
    against: dict[str, float]

    def residual(self, polarity: str | None = None) -> float:
        """The residual with ``polarity``, or with the better one (None)."""
        if polarity is None:
            return min(self.against.values())
        return self.against[polarity]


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


def against(
    commands: Sequence[np.ndarray], reference: Sequence[np.ndarray], *, per_episode: bool = False
) -> dict[str, float]:
    """``{polarity: residual}``: the share of the fingers' first response that goes against the
    polarity. Each step's command change is multiplied by the reference's change over the next
    :data:`FIRST_RESPONSE` steps (before a later command moves it); a physical reference rises
    when the fingers open, so ``open_high`` is contradicted where the two have opposite signs.
    ``per_episode``: each episode takes its better polarity (a toggle's level has no known sign).
    """
    R = FIRST_RESPONSE

    def episodes() -> Iterator[tuple[float, float, float]]:
        for c, r in zip(commands, reference, strict=True):
            n = len(c) - R
            if n < 2:
                continue
            w = np.diff(c[:n], prepend=c[0]) * (r[R : R + n] - r[:n])
            yield (
                float(np.sum(np.maximum(-w, 0.0))),
                float(np.sum(np.maximum(w, 0.0))),
                float(np.sum(np.abs(w))),
            )

    return _shares(episodes(), per_episode)


def follows(
    commands: Sequence[np.ndarray], reference: Sequence[np.ndarray], *, per_episode: bool = False
) -> dict[str, float]:
    """``{polarity: residual}``: the share of the reference's whole motion that the commands do
    not explain. After each change of the command the reference may move only the commanded way
    until the next change (a gripper closes or opens, then rests); every step it moves the other
    way, and every step it moves before the episode's first change, counts against. A column of
    the state that is not the gripper (a joint, a velocity) moves all the time, whatever the
    command, so this tells the gripper state among such columns even from a few commands, where
    :func:`against`, which looks at the first response only, cannot."""

    def episodes() -> Iterator[tuple[float, float, float]]:
        for c, r in zip(commands, reference, strict=True):
            if len(c) < 2:
                continue
            change = np.diff(c, prepend=c[0])
            direction = np.zeros(len(c))
            steps = np.flatnonzero(change != 0)
            for k, t in enumerate(steps):
                stop = steps[k + 1] if k + 1 < len(steps) else len(c)
                direction[t:stop] = np.sign(change[t])
            dr = np.diff(r, append=r[-1])  # the motion from step t to t + 1
            before = float(np.sum(np.abs(dr[direction == 0])))
            opposite = float(np.sum(np.maximum(-direction * dr, 0.0))) + before
            same = float(np.sum(np.maximum(direction * dr, 0.0))) + before
            yield opposite, same, float(np.sum(np.abs(dr)))

    return _shares(episodes(), per_episode)


def _shares(episodes: Iterable[tuple[float, float, float]], per_episode: bool) -> dict[str, float]:
    """``{polarity: residual}`` from each episode's ``(against open_high, against closed_high,
    total)``; ``per_episode``: each episode takes its better polarity."""
    out = {"open_high": 0.0, "closed_high": 0.0}
    total = 0.0
    for opposite, same, weight in episodes:
        if per_episode:
            opposite = same = min(opposite, same)
        out["open_high"] += opposite
        out["closed_high"] += same
        total += weight
    if total <= 0:
        return {k: float("nan") for k in out}
    return {k: v / total for k, v in out.items()}


def gripper_tests(
    action_columns: Mapping[int, Sequence[np.ndarray]],
    reference: Sequence[np.ndarray],
    *,
    whole: bool = False,
) -> list[GripperTest]:
    """Every (column, mode) hypothesis of the candidate ``action_columns`` (per episode) against
    the ``reference`` opening (per episode): by the first response (:func:`against`), or by the
    whole motion of the reference (``whole``: :func:`follows`)."""
    test = follows if whole else against
    out = []
    for column, series in action_columns.items():
        for mode in GRIPPER_MODES:
            commands = [rebuild(v, mode) for v in series]
            out.append(GripperTest(column, mode, test(commands, reference,
                                                      per_episode=mode == "toggle")))  # fmt: skip
    return out


def named_range(lo: float, hi: float) -> str:
    """``[0, 1]``, ``[-1, 1]`` or the numbers."""
    for a, b in ((0.0, 1.0), (-1.0, 1.0)):
        if abs(lo - a) < 1e-6 and abs(hi - b) < 1e-6:
            return f"[{a:g}, {b:g}]"
    return f"[{lo:.6g}, {hi:.6g}]"


__all__ = [
    "FIRST_RESPONSE",
    "GripperTest",
    "against",
    "follows",
    "gripper_tests",
    "named_range",
    "rebuild",
]
