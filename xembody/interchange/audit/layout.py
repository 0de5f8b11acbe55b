"""The state's layout: which of its columns are the end-effector position and the rotation.

A state vector holds the position (3 columns) with the rotation directly after it, anywhere
among other columns: joints, velocities, the gripper, flags (Berkeley UR5's ``robot_state`` is
six joints, then xyz, a quaternion and the gripper). Every 3-column block that moves is a
candidate position block, and the readings of the columns after it
(:func:`~xembody.interchange.audit.motion.state_candidates`) are its rotation's. A layout is a
hypothesis like the others: the motion of its columns must follow the action, and with joints
and a robot its poses must match forward kinematics. The tests of every block are pooled, so
the blocks compete in one decision: a block of joint angles, or a second 3-vector that moves like
a position (a velocity, an object held in the gripper) loses to the position by the margins of
the decision rule or leaves the layout undetermined, naming both.

The search runs in two passes so that wide states stay cheap: first the translation fits of
every block (:meth:`~xembody.interchange.audit.motion.Search.translations`), then the rotation
tests of the blocks with a combination that survives the pruning against the best translation
of all blocks (:func:`~xembody.interchange.audit.motion.prunable`; a block whose translation
nothing tests, as in episodes too short for a fit, is not searched further), and again against
the best residual with its rotation when that is larger (the pruned ones' translation residual
is a lower bound of their residual, which must never beat a tested one). With forward kinematics, a block also
survives when its positions are a linear function of the TCP pose (:func:`fk_screen`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from xembody.interchange.audit.fit import relative_residual, variation
from xembody.interchange.audit.motion import (
    HOPELESS,
    PRUNE_RATIO,
    Hypothesis,
    Search,
    StateCandidate,
    Timeline,
    amend,
    best_full,
    prunable,
    state_candidates,
)


def position_blocks(state: np.ndarray) -> list[int]:
    """The first columns of every 3-column block of ``state  # (P, S)`` in which a column moves."""
    moving = np.ptp(state, axis=0) > 0 if len(state) else np.zeros(state.shape[1], dtype=bool)
    return [p for p in range(state.shape[1] - 2) if bool(moving[p : p + 3].any())]


def block_candidates(state: np.ndarray, p: int) -> list[StateCandidate]:
    """The readings of the rotation after the position block at column ``p``."""
    rest = state[:, p + 3 :]
    return state_candidates(rest if rest.shape[1] else None, index=p + 3)


@dataclass(frozen=True)
class StateSearch:
    """The end-effector ``hypotheses`` of every position block (``Hypothesis.position_index``;
    ``Hypothesis.state`` indexes ``candidates``, the rotation readings of the blocks that
    survived the first pass), the blocks tried, and the forward kinematics screen's residual of
    each block (empty without forward kinematics)."""

    hypotheses: list[Hypothesis]
    candidates: list[StateCandidate]
    blocks: tuple[int, ...]
    screen: dict[int, float]


def search_state(
    timeline: Timeline,
    action: np.ndarray,
    state: np.ndarray,
    fk: np.ndarray | None = None,
    *,
    tracking: bool = False,
    bound: float | None = None,
) -> StateSearch:
    """The end-effector search over every layout of ``state`` (module docstring). ``fk``: the
    canonical TCP poses ``(P, 4, 4)`` (blocks matching them survive the first pass);
    ``tracking``: the filter fits of commands reached with a delay
    (:meth:`~xembody.interchange.audit.motion.Search.tracking`) instead of step-by-step ones;
    ``bound``: the residual another hypothesis reaches (the best joint one): combinations far
    above it are pruned as they are against the best end-effector residual."""
    blocks = position_blocks(state)
    screen = fk_screen(state, fk, blocks) if fk is not None else {}
    first: dict[int, list[Hypothesis]] = {}
    for p in blocks:
        search = _search(timeline, action, state, p, block_candidates(state, p))
        first[p] = search.tracking() if tracking else search.translations()
    tested = [h.r_translation for hs in first.values() for h in hs if np.isfinite(h.r_translation)]
    best = _lowest(min(tested) if tested else float("nan"), bound)

    def rotation_pass(threshold: float) -> tuple[list[Hypothesis], list[StateCandidate]]:
        fk_best = min(screen.values()) if screen else float("nan")
        hypotheses: list[Hypothesis] = []
        candidates: list[StateCandidate] = []
        for p in blocks:
            survives = any(
                np.isfinite(h.r_translation) and not prunable(h.r_translation, threshold)
                for h in first[p]
            )
            if screen and np.isfinite(screen[p]):
                survives |= screen[p] <= HOPELESS and screen[p] <= PRUNE_RATIO * max(fk_best, 1e-9)
            if not survives:  # the translation alone rules the block out: no rotation reading
                hypotheses += [amend(h, state=None, pruned=True) for h in first[p]]
                continue
            mine = block_candidates(state, p)
            offset = len(candidates)
            candidates += mine
            if tracking:
                found = first[p]
            else:
                found = _search(timeline, action, state, p, mine).rotations(first[p], threshold)
            hypotheses += [
                h if h.state is None else amend(h, state=h.state + offset) for h in found
            ]
        return hypotheses, candidates

    hypotheses, candidates = rotation_pass(best)
    if not tracking:
        full = _lowest(best_full(hypotheses), bound)
        combos = [h.r_translation for hs in first.values() for h in hs]
        if any(prunable(r, best) != prunable(r, full) for r in combos):
            hypotheses, candidates = rotation_pass(full)
    return StateSearch(hypotheses, candidates, tuple(blocks), screen)


def _lowest(residual: float, bound: float | None) -> float:
    """The smaller of a residual and ``bound`` (NaN: neither is finite)."""
    finite = [r for r in (residual, bound) if r is not None and np.isfinite(r)]
    return min(finite) if finite else float("nan")


def _search(
    timeline: Timeline, action: np.ndarray, state: np.ndarray, p: int, cands: list[StateCandidate]
) -> Search:
    after = state[:, p + 3 : p + 6]
    coordinates = after if after.shape[1] == 3 else None
    return Search(timeline, action, state[:, p : p + 3], cands, None, p, coordinates)


def fk_screen(state: np.ndarray, fk: np.ndarray, blocks: list[int]) -> dict[int, float]:
    """For each block, how far its positions are from a linear function of the TCP pose.

    The data's position is ``p_D = c R_X p_F + R_X R_F y + x`` (:mod:`~xembody.interchange.audit.
    frames`): linear in the TCP position ``p_F``, the entries of its rotation ``R_F`` and a
    constant, whatever the frames and the unit. The relative residual of that least-squares fit
    (NaN: too few rows to test it) screens the blocks before any rotation reading is fitted."""
    n = len(fk)
    features = np.concatenate([fk[:, :3, 3], fk[:, :3, :3].reshape(n, 9), np.ones((n, 1))], axis=1)
    out: dict[int, float] = {}
    for p in blocks:
        y = state[:, p : p + 3]
        scale = variation(y)
        if n < 2 * features.shape[1] or scale <= 1e-12:
            out[p] = float("nan")
            continue
        sol, *_ = np.linalg.lstsq(features, y, rcond=None)
        out[p] = relative_residual(np.linalg.norm(y - features @ sol, axis=1), scale)
    return out


__all__ = ["StateSearch", "block_candidates", "fk_screen", "position_blocks", "search_state"]
