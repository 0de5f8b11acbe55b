"""The audit: every convention of a source's data decided by hypothesis testing.

:func:`infer` takes an :class:`~xembody.interchange.audit.data.AuditData` and returns an
:class:`~xembody.interchange.audit.report.AuditResult`: one
:class:`~xembody.interchange.audit.findings.Finding` per convention and the
:class:`~xembody.normalize.conventions.Conventions` they make up (undetermined where the data
cannot tell). The order:

1. the rate, from timestamps (or the rate the source declares);
2. the motion search (:mod:`~xembody.interchange.audit.motion`) on a sample of episodes: action
   kind, lag, frame, translation and rotation encodings, the state's rotation representation;
3. with joints and a robot, the state against forward kinematics
   (:mod:`~xembody.interchange.audit.frames`): base and TCP frames, position unit;
4. the gripper (:mod:`~xembody.interchange.audit.gripper`);
5. the winning hypothesis re-scored on every episode
   (:mod:`~xembody.interchange.audit.consistency`): the episodes that follow another convention.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from xembody.interchange.audit.data import AuditData, AuditEpisode
from xembody.interchange.audit.findings import (
    MEDIUM_RATIO,
    MEDIUM_RESIDUAL,
    RESIDUAL_FLOOR,
    Finding,
    decide,
    fmt,
    stated,
    undetermined,
)
from xembody.interchange.audit.fit import affine_residual
from xembody.interchange.audit.frames import FrameFit, fit_frames
from xembody.interchange.audit.gripper import (
    GripperTest,
    gripper_tests,
    named_range,
)
from xembody.interchange.audit.layout import search_state
from xembody.interchange.audit.motion import (
    PLAIN,
    SEARCH_ROWS,
    Hypothesis,
    Search,
    StateCandidate,
    Timeline,
    state_candidates,
)
from xembody.normalize.conventions import (
    LENGTH_UNITS,
    ActionConventions,
    Conventions,
    GripperEncoding,
    Scaling,
    StateConventions,
    Undetermined,
    is_determined,
)
from xembody.normalize.gripper import OPENING_SCALE_M
from xembody.normalize.rotations import ANGLE_UNITS, Q_REF_XYZW, ROTATION_SIZES
from xembody.robots.transforms import Transform

#: Relative tolerance of a scale read as a unit (1, 0.01, 0.001 m; 1 rad, 1 deg).
UNIT_TOLERANCE = 1e-3
#: Relative tolerance of those readings for commands reached with a delay (a filter's gain).
TRACKED_TOLERANCE = 0.05
#: A delta or toggle gripper column is zero but on at most this fraction of the steps (its
#: entries are the changes of a command that holds its level).
SPARSE_FRACTION = 0.2
#: A rate is stated when every time step is within this fraction of the median one.
RATE_JITTER = 0.05


@dataclass(frozen=True)
class _Sample:
    episodes: list[AuditEpisode]
    timeline: Timeline
    action: np.ndarray
    state: np.ndarray | None
    joints: np.ndarray | None
    fk: np.ndarray | None  # (P, 4, 4) canonical TCP poses
    gripper_width: np.ndarray | None  # (P,) finger gap by FK of the gripper joints


def _sample(data: AuditData, limit: int = SEARCH_ROWS) -> _Sample:
    """Evenly spaced episodes with at most ``limit`` rows in all (at least one episode)."""
    episodes = list(data.episodes)
    total = sum(e.num_steps for e in episodes)
    if total > limit:
        step = total / limit
        chosen, rows = [], 0
        for i in np.unique(np.linspace(0, len(episodes) - 1, num=max(1, int(len(episodes) / step)))
                           .astype(int)):  # fmt: skip
            chosen.append(episodes[i])
            rows += episodes[i].num_steps
            if rows >= limit:
                break
        episodes = chosen
    return _concat(data, episodes)


def _concat(data: AuditData, episodes: list[AuditEpisode]) -> _Sample:
    lengths = np.array([e.num_steps for e in episodes])
    action = np.concatenate([e.action for e in episodes])
    state = np.concatenate([e.state for e in episodes]) if data.has_state else None
    joints = np.concatenate([e.joints for e in episodes]) if data.has_joints else None
    fk = width = None
    robot = data.robot
    if robot is not None and joints is not None and joints.shape[1] >= robot.dof:
        from xembody.normalize.state import gripper_widths, tcp_poses

        fk = tcp_poses(robot, joints[:, : robot.dof])
        grip = None
        if episodes[0].gripper_joints is not None:
            grip = np.concatenate([e.gripper_joints for e in episodes])  # type: ignore[misc]
        if grip is not None and robot.gripper.joint_names:
            width = gripper_widths(robot, grip, (len(grip),))
    return _Sample(episodes, Timeline(lengths), action, state, joints, fk, width)


def _episode_start(timeline: Timeline) -> np.ndarray:
    return np.repeat(timeline.pose_offset, timeline.lengths)


def _split(values: np.ndarray, timeline: Timeline) -> list[np.ndarray]:
    return np.split(values, np.cumsum(timeline.lengths)[:-1])


# --- rate ----------------------------------------------------------------------------------------


def _rate(data: AuditData) -> Finding:
    steps = [np.diff(e.timestamps) for e in data.episodes if e.timestamps is not None]
    if not steps:
        if data.fps:
            return stated("control_hz", float(data.fps), f"{data.fps:g} Hz",
                          "declared by the source (no timestamps to check it)", "medium")  # fmt: skip
        return undetermined("control_hz", "no timestamps, and the source declares no rate")
    dt = np.concatenate(steps)
    if np.any(dt <= 0):
        return undetermined("control_hz", "timestamps do not increase")
    median = float(np.median(dt))
    spread = float(np.max(np.abs(dt - median)) / median)
    hz = 1.0 / median
    if spread > RATE_JITTER:
        return undetermined(
            "control_hz", f"time steps vary by {spread:.0%} around {median * 1e3:.4g} ms"
        )
    hz = _snap(hz, 1e-3)
    note = (
        f"; the source declares {data.fps:g} Hz" if data.fps and abs(data.fps - hz) > 1e-3 else ""
    )
    return stated("control_hz", hz, f"{hz:g} Hz",
                  f"timestamps: median step {median * 1e3:.4g} ms, spread {spread:.1%}{note}")  # fmt: skip


def _snap(value: float, tol: float) -> float:
    """``value`` rounded to 4 significant digits when that moves it by less than ``tol``."""
    if value == 0 or not math.isfinite(value):
        return value
    rounded = float(f"{value:.4g}")
    return rounded if abs(rounded - value) <= tol * abs(value) else value


# --- profiles ------------------------------------------------------------------------------------


def _profile(hyps: Iterable[Hypothesis], key: Callable[[Hypothesis], Any]) -> dict[Any, float]:
    out: dict[Any, float] = {}
    for h in hyps:
        v = key(h)
        r = h.residual
        if v is None or not math.isfinite(r):
            continue
        out[v] = min(out.get(v, math.inf), r)
    return out


def _best(hyps: Iterable[Hypothesis]) -> Hypothesis | None:
    tested = [h for h in hyps if math.isfinite(h.residual) and not h.pruned]
    return min(tested, key=lambda h: h.residual) if tested else None


def _kind_name(kind: str) -> str:
    return {
        "joint_motion": "joint delta or velocity",
        PLAIN: "the state columns' own change or values",
    }.get(kind, kind)


#: Why an action that a block of state columns explains as plain coordinates tells no kind.
PLAIN_REASON = (
    "the action follows state columns {cols} column by column, as it would follow joint "
    "positions held in the state ({words}), and no test shows those columns are an end-effector "
    "pose: their rotation columns change as plain coordinates, and there are no joints with a "
    "robot (--robot) to check them against forward kinematics; if they are joints, name them "
    "with --joints-key KEY[a:b]"
)


def _plain_competitors(
    hyps: list[Hypothesis],
    cands: Sequence[StateCandidate],
    fk_fits: dict[int, FrameFit],
    joints: bool,
) -> list[Hypothesis]:
    """``hyps`` without the :data:`PLAIN` competitors that are moot: all of them when the
    dataset names its joints (joint hypotheses then test that reading), and those of a block
    whose poses forward kinematics confirms."""
    if joints:
        return [h for h in hyps if h.kind != PLAIN]
    posed = {
        int(cands[s].index or 3) - 3
        for s, fit in fk_fits.items()
        if math.isfinite(fit.relative) and fit.relative <= MEDIUM_RESIDUAL
    }
    return [h for h in hyps if h.kind != PLAIN or h.position_index not in posed]


def _kind(hyps: list[Hypothesis]) -> Finding:
    """The ``action.kind`` finding; the state's columns as plain coordinates (:data:`PLAIN`)
    compete, and when they win the kind is undetermined (they may be joints or a pose)."""
    f = decide("action.kind", _profile(hyps, lambda h: h.kind), name=_kind_name,
               unexcited="neither the end-effector state nor the joints move")  # fmt: skip
    best = _best([h for h in hyps if h.kind == PLAIN])
    if best is None or not best.residual <= MEDIUM_RESIDUAL:
        return f
    won = f.value == PLAIN
    tied = not f.determined and f.runner_up == _kind_name(PLAIN)
    if not (won or tied):
        return f
    p = int(best.position_index or 0)
    words = "their per-step change" if best.frame == "delta" else "their values"
    reason = PLAIN_REASON.format(cols=f"{p}-{p + 5}", words=f"{words}, lag {best.lag}")
    evidence = f"residual {fmt(best.residual)} ({_kind_name(PLAIN)})"
    ee = _best([h for h in hyps if h.kind in ("ee_delta", "ee_absolute")])
    if ee is not None:
        evidence += f", {fmt(ee.residual)} ({ee.kind})"
    return undetermined("action.kind", reason, f"{evidence}: {reason}")


def _plain_competes(kind: Finding, hyps: list[Hypothesis]) -> str | None:
    """Why the state's layout is undetermined when the kind is for want of a pose test: the
    :data:`PLAIN` reading won, or fits about as well as the best end-effector one."""
    if kind.determined:
        return None
    plain = _best([h for h in hyps if h.kind == PLAIN])
    ee = _best([h for h in hyps if h.kind in ("ee_delta", "ee_absolute")])
    if plain is None or ee is None or not plain.residual <= MEDIUM_RESIDUAL:
        return None
    if plain.residual > MEDIUM_RATIO * max(ee.residual, RESIDUAL_FLOOR):
        return None
    return (
        "the state's columns may be joint positions rather than an end-effector pose "
        "(see action.kind)"
    )


# --- scalings ------------------------------------------------------------------------------------


def _classify_scale(
    alpha: np.ndarray,
    beta: np.ndarray,
    spread: float,
    stored: np.ndarray,
    units: dict[str, float],
    tolerance: float = UNIT_TOLERANCE,
) -> tuple[str, Scaling, str]:
    """``(unit, scaling, words)`` of a fitted ``physical = alpha * stored + beta`` (``alpha`` in
    the base unit of ``units``; ``spread``: the physical values' RMS variation; ``tolerance``:
    relative, of a scale read as a unit or as one scale for every dimension)."""
    a = np.asarray(alpha, np.float64)
    b = np.asarray(beta, np.float64)
    n = len(a)
    loose = tolerance > UNIT_TOLERANCE
    no_offset = bool(np.all(np.abs(b) <= (tolerance if loose else 1e-4) * max(spread, 1e-12)))
    uniform = bool(np.ptp(a) <= 2 * tolerance * np.max(np.abs(a)))
    if no_offset and uniform:
        mean_a = float(np.mean(a))
        for name, factor in units.items():
            if abs(mean_a - factor) <= tolerance * factor:
                return name, Scaling.fixed(1.0, n), name
        base = next(iter(units))
        if loose:  # a tracked gain: read as the round scale it is near, or not at all
            rounded = _round_scale(mean_a, tolerance)
            if rounded is None:
                return base, Scaling(tuple(a), tuple(b), "fixed"), f"gain {mean_a:.4g} {base}"
            words = f"fixed scale: {rounded:.6g} {base} = 1.0 (a tracked gain of {mean_a:.4g})"
            return base, Scaling.fixed(rounded, n), words
        s = _snap(mean_a, 1e-5)
        return base, Scaling.fixed(s, n), f"fixed scale: {s:.6g} {base} = 1.0"
    base = next(iter(units))
    z = np.asarray(stored, np.float64)
    if np.allclose(z.mean(axis=0), 0, atol=1e-3) and np.allclose(z.std(axis=0), 1, atol=1e-3):
        kind, words = "mean_std", "normalized by mean/std"
    elif np.allclose(z.min(axis=0), -1, atol=1e-3) and np.allclose(z.max(axis=0), 1, atol=1e-3):
        kind, words = "bounds", "normalized to [-1, 1] by bounds"
    else:
        kind, words = "fixed", "affine"
    scale = Scaling(tuple(float(v) for v in a), tuple(float(v) for v in b), kind)
    return base, scale, f"{words} (scale {_vec(a)} {base}, offset {_vec(b)} {base})"


def _tidy_number(v: float) -> float:
    """``v`` rounded to 6 decimals when that moves it by less than 1e-7 (float32 noise)."""
    r = round(float(v), 6)
    return r if abs(r - v) < 1e-7 else float(v)


def _round_scale(value: float, tolerance: float) -> float | None:
    """The round scale (1, 2, 2.5 or 5 times a power of ten) within ``tolerance`` of ``value``."""
    if value <= 0:
        return None
    exponent = math.floor(math.log10(value))
    for mantissa in (1.0, 2.0, 2.5, 5.0, 10.0):
        candidate = mantissa * 10.0**exponent
        if abs(candidate - value) <= tolerance * value:
            return float(f"{candidate:.6g}")
    return None


def _vec(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"


# --- the audit -----------------------------------------------------------------------------------


@dataclass
class _Findings:
    items: list[Finding]

    def add(self, finding: Finding) -> Finding:
        self.items.append(finding)
        return finding


def infer(data: AuditData) -> tuple[list[Finding], Conventions, dict[str, Any]]:
    """The findings, the conventions they make up and a summary of the search (timings, sizes)."""
    started = time.perf_counter()
    out = _Findings([])
    rate = out.add(_rate(data))
    hz = rate.value if rate.determined else None
    sample = _sample(data)
    S = sample.state.shape[1] if sample.state is not None else 0
    cands: list[StateCandidate] = []
    screen: dict[int, float] = {}
    ee_hyps: list[Hypothesis] = []
    fk_search = None
    joint_hyps = Search(sample.timeline, sample.action, None, [], _arm_joints(sample, data)).joint()
    joint_best = _best(joint_hyps)
    if sample.state is not None:
        found = search_state(sample.timeline, sample.action, sample.state, sample.fk,
                             bound=joint_best.residual if joint_best is not None else None)  # fmt: skip
        cands, ee_hyps, screen = found.candidates, found.hypotheses, found.screen
    elif sample.fk is not None:
        cands = state_candidates(None, forward=sample.fk[:, :3, :3])
        fk_search = Search(sample.timeline, sample.action, sample.fk[:, :3, 3], cands, None)
        ee_hyps = fk_search.end_effector()
    hyps = ee_hyps + joint_hyps
    summary: dict[str, Any] = {
        "hypotheses": len(hyps),
        "search_episodes": len(sample.episodes),
        "search_rows": int(sample.timeline.lengths.sum()),
    }

    exact = _best(hyps)
    tracking = False
    if exact is None or exact.residual > MEDIUM_RESIDUAL:
        # nothing explains the motion step by step: commands reached with a delay?
        tracked_cands = cands
        if sample.state is not None:
            found = search_state(sample.timeline, sample.action, sample.state, sample.fk,
                                 tracking=True)  # fmt: skip
            tracked, tracked_cands = found.hypotheses, found.candidates
        else:
            tracked = fk_search.tracking() if fk_search is not None else []
        best_tracked = _best(tracked)
        if best_tracked is not None and best_tracked.residual <= MEDIUM_RESIDUAL:
            hyps = tracked + joint_hyps
            cands = tracked_cands
            tracking = True
    summary["tracking"] = tracking
    fk_fits = _fk_fits(sample, cands) if sample.fk is not None and sample.state is not None else {}
    hyps = _plain_competitors(hyps, cands, fk_fits, bool(joint_hyps))
    first = len(out.items)
    kind_f = out.add(_kind(hyps))
    kind = kind_f.value if kind_f.determined else None
    plain = _plain_competes(kind_f, hyps)
    pool = [h for h in hyps if (kind is None or h.kind == kind) and h.kind != PLAIN]
    best = _best(pool)
    if kind == "joint_motion" and best is not None and best.joints_fit is not None:
        kind_f = out.items[-1] = _joint_motion_kind(kind_f, best, hz)

    if tracking:
        lag_f = out.add(undetermined("action.lag", TRACKED_LAG))
    else:
        lag_f = out.add(decide("action.lag", _profile(pool, lambda h: h.lag),
                               name=lambda k: f"{k} (action t reached at state t+{k})"))  # fmt: skip
    if lag_f.determined:
        pool = [h for h in pool if h.lag == lag_f.value]
        best = _best(pool)
    ee = kind in ("ee_delta", "ee_absolute")
    frame_f = None
    if kind == "ee_delta":
        frame_f = out.add(decide("action.frame", _profile(pool, lambda h: h.frame),
                                 tie=_frame_tie(sample, cands, best)))  # fmt: skip
        if frame_f.determined:
            pool = [h for h in pool if h.frame == frame_f.value]
            best = _best(pool)

    # the state's layout, position unit and frames (FK), rotation
    motion = ee and not tracking
    joint_kind = kind is not None and not ee
    position_f = _state_layout(out, pool, cands, fk_fits, screen, motion, not joint_kind, data, S,
                               plain)  # fmt: skip
    position = position_f.value if position_f is not None and position_f.determined else None
    if position is not None:
        pool = [h for h in pool if h.position_index in (None, position)]
        best = _best(pool)
        at = position + 3
        fk_fits = {k: v for k, v in fk_fits.items() if cands[k].index == at}
    state_rot_f, state_unit_f, state_pool, rot_size = _state_rotation(
        out, pool, cands, fk_fits, motion, data, position_f
    )
    if state_pool is not None:
        pool = state_pool
        best = _best(pool)
    rotation_at = _rotation_index(out, position_f, state_rot_f, rot_size, S) if S else None
    chosen_state = _chosen_state(cands, state_rot_f, state_unit_f, rotation_at)
    chosen_fit = fk_fits.get(chosen_state) if chosen_state is not None else None
    pos_unit_f = out.add(_position_unit(sample, chosen_fit, data, bool(fk_fits), position))
    frames_f = _frames_findings(out, chosen_fit, sample, data, bool(fk_fits))
    quat_f = out.add(_quat_sign(sample, state_rot_f, rotation_at))

    # action encodings
    trans = rot = rot_scale = None
    if ee and best is not None:
        trans = out.add(_translation(pool, best, sample, pos_unit_f))
        rot = out.add(
            undetermined("action.rotation", TRACKED_ROTATION)
            if tracking
            else _action_rotation(pool, sample, cands, best)
        )
        if rot.determined:
            pool = [h for h in pool if h.rotation == rot.value]
            best = _best(pool) or best
        rot_scale = out.add(_rotation_scale(pool, rot, best, sample))
    # gripper
    used_action = _used_action_columns(best, kind, sample)
    used_state = None
    if position is not None and (rot_size == 0 or (rotation_at is not None and rot_size)):
        used_state = set(range(position, position + 3))
        if rotation_at is not None and rot_size:
            used_state |= set(range(rotation_at, rotation_at + rot_size))
    grip = _gripper(out, sample, used_action, used_state, data)

    if tracking:
        _cap_tracking(out, first)
        out.add(undetermined("consistency", "the commands are reached with a delay (see "
                             "action.kind); episodes are not re-scored"))  # fmt: skip
    else:
        out.add(_consistency(data, best, state_rot_f, state_unit_f, rotation_at))
    conventions = _conventions(
        data, sample, rate, kind_f, lag_f, frame_f, best, trans, rot, rot_scale, state_rot_f,
        state_unit_f, pos_unit_f, quat_f, frames_f, grip, position_f, rotation_at,
    )  # fmt: skip
    summary["seconds"] = time.perf_counter() - started
    return out.items, conventions, summary


#: Why the lag is not decided for commands reached with a delay.
TRACKED_LAG = (
    "the motion follows the action with a delay, which an offset of the recorded action by a "
    "step cannot be told from (smooth commands predict their neighbours)"
)
#: Why the action's rotation is not decided for commands reached with a delay.
TRACKED_ROTATION = (
    "the motion follows the action with a delay, and rotation representations differ only in "
    "what a step-by-step motion shows"
)


def _cap_tracking(out: _Findings, first: int) -> None:
    """Findings about the action's motion decided on tracked commands: at most medium."""
    for k in range(first, len(out.items)):
        f = out.items[k]
        if f.field.startswith("action.") and not f.field.startswith("action.gripper") and (
            f.confidence == "high"
        ):  # fmt: skip
            out.items[k] = replace(
                f, confidence="medium",
                evidence=f"{f.evidence}; commands reached with a delay (filter fit)",
            )  # fmt: skip


def _consistency(
    data: AuditData,
    best: Hypothesis | None,
    rot: Finding | None,
    unit: Finding | None,
    rotation_at: int | None,
) -> Finding:
    """The winner re-scored on every episode (:mod:`~xembody.interchange.audit.consistency`)."""
    from xembody.interchange.audit.consistency import consistency, episode_residuals

    if best is None or not best.residual <= MEDIUM_RESIDUAL:
        # an episode can only be said to follow, or not, a hypothesis that explains the data
        return undetermined("consistency", "no hypothesis explains the data")
    rep = str(rot.value) if rot is not None and rot.determined else None
    angle = str(unit.value) if unit is not None and unit.determined else "rad"
    fk = None
    if not data.has_state and data.robot is not None and data.has_joints:
        from xembody.normalize.state import tcp_poses

        robot = data.robot
        fk = [tcp_poses(robot, e.joints[:, : robot.dof]) for e in data.episodes]  # type: ignore[index]
    residuals = episode_residuals(data.episodes, best, rep, angle, fk, rotation_at)
    return consistency(data.episodes, residuals)


def _arm_joints(sample: _Sample, data: AuditData) -> np.ndarray | None:
    if sample.joints is None:
        return None
    if data.robot is not None and sample.joints.shape[1] >= data.robot.dof:
        return sample.joints[:, : data.robot.dof]
    return sample.joints


def _joint_motion_kind(f: Finding, best: Hypothesis, hz: float | None) -> Finding:
    assert best.joints_fit is not None
    alpha = float(np.median(best.joints_fit.alpha))
    if abs(alpha - 1.0) <= UNIT_TOLERANCE:
        return Finding("action.kind", "joint_delta", "joint_delta", f.confidence,
                       f"{f.evidence}; joint motion per step x {alpha:.4g}", f.winner_residual,
                       f.runner_up, f.runner_up_residual)  # fmt: skip
    if hz is not None and abs(alpha * hz - 1.0) <= 1e-2:
        return Finding("action.kind", "joint_velocity", "joint_velocity", f.confidence,
                       f"{f.evidence}; joint motion = action x {alpha:.4g} s (1/{hz:g} Hz)",
                       f.winner_residual, f.runner_up, f.runner_up_residual)  # fmt: skip
    return undetermined(
        "action.kind",
        f"the action is joint motion x {alpha:.4g}: a velocity at {1 / alpha:.4g} Hz or a scaled "
        + ("delta; no timestamps to tell" if hz is None else f"delta (the rate is {hz:g} Hz)"),
        f.evidence,
    )


def _frame_tie(sample: _Sample, cands: Sequence[StateCandidate], best: Hypothesis | None) -> str:
    if best is not None and best.state is not None:
        R = cands[best.state].R
        spread = np.degrees(
            np.max(np.linalg.norm(R - R.mean(axis=0), axis=(1, 2))) / np.sqrt(8) * 2
        )
        return (
            "base and tool frame predict the same motion: the orientation barely changes "
            f"(within {spread:.2g} deg) and is aligned with the base axes"
        )
    return "base and tool frame predict the same motion"


def _state_profile(
    pool: list[Hypothesis], fk_fits: dict[int, FrameFit], motion: bool
) -> dict[int, float]:
    """``{state reading: residual}``: the best motion hypothesis of each reading (``motion``:
    the pool's end-effector hypotheses test it), the larger with its forward kinematics fit."""
    profile: dict[int, float] = {}
    if motion:
        for h in pool:
            if h.state is not None and math.isfinite(h.residual):
                profile[h.state] = min(profile.get(h.state, math.inf), h.residual)
    for s, fit in fk_fits.items():
        r = fit.relative
        if math.isfinite(r):
            profile[s] = max(profile[s], r) if s in profile else r
    return profile


def _block_words(p: int) -> str:
    return f"columns {p}-{p + 2}"


def _state_layout(
    out: _Findings,
    pool: list[Hypothesis],
    cands: Sequence[StateCandidate],
    fk_fits: dict[int, FrameFit],
    screen: dict[int, float],
    motion: bool,
    ee: bool,
    data: AuditData,
    S: int,
    plain: str | None = None,
) -> Finding | None:
    """The ``state.position_index`` finding (:mod:`~xembody.interchange.audit.layout`): each
    position block is scored by its best reading's residual (motion and forward kinematics, as
    the state's rotation is), or, without a reading, by its translation and forward kinematics
    screen alone (a lower bound, so such a block can only look closer to the winner). ``plain``:
    why the state's columns may be no pose at all (:func:`_plain_competes`)."""
    if not data.has_state:
        return None
    if S < 3:
        return out.add(undetermined("state.position_index", "the state has fewer than 3 columns"))
    if plain is not None:
        return out.add(undetermined("state.position_index", plain))
    profile: dict[int, float] = {}
    for s, r in _state_profile(pool, fk_fits, motion).items():
        p = int(cands[s].index or 3) - 3
        profile[p] = min(profile.get(p, math.inf), r)
    bounds: dict[int, list[float]] = {}
    if ee:
        for h in pool:
            at = h.position_index
            if at is not None and at not in profile and math.isfinite(h.r_translation):
                parts = bounds.setdefault(at, [math.inf])
                parts[0] = min(parts[0], h.residual if math.isfinite(h.residual) else math.inf)
    for at, r in screen.items():
        if at not in profile and math.isfinite(r):
            bounds.setdefault(at, [math.inf] if ee else []).append(r)
    for at, parts in bounds.items():
        finite = [r for r in parts if math.isfinite(r)]
        if finite and len(finite) == len(parts):
            profile[at] = max(finite)
    unexcited = (
        "the actions are joint commands and there are no joints with a robot (--robot) to test "
        "the state against"
        if not ee
        else "no block of state columns moves"
    )
    return out.add(decide("state.position_index", profile, name=_block_words, unexcited=unexcited))


def _state_rotation(
    out: _Findings,
    pool: list[Hypothesis],
    cands: Sequence[StateCandidate],
    fk_fits: dict[int, FrameFit],
    ee: bool,
    data: AuditData,
    position: Finding | None,
) -> tuple[Finding | None, Finding | None, list[Hypothesis] | None, int | None]:
    """The state's rotation and unit findings (readings of the columns after the decided
    ``position`` block), the pool narrowed to the chosen reading, and the number of rotation
    columns (0: none; None: the readings that fit differ in size)."""
    if not data.has_state:
        return None, None, None, 0
    if position is None or not position.determined:
        why = (
            "the state's position block is undetermined, so which columns hold its rotation is too"
        )
        f = out.add(undetermined("state.rotation", why))
        if any(c.unit == "deg" for c in cands):
            out.add(undetermined("state.rotation_unit", why))
        return f, None, None, None
    at = int(position.value) + 3
    mine = {s for s, c in enumerate(cands) if c.index == at}
    if not mine:
        f = out.add(undetermined(
            "state.rotation", f"no rotation columns after the position ({_block_words(at - 3)})"
        ))  # fmt: skip
        return f, None, None, 0
    profile_by = {s: r for s, r in _state_profile(pool, fk_fits, ee).items() if s in mine}
    if not profile_by:
        why = ("the actions are joint commands and there are no joints with a robot (--robot) to "
               "test the state against") if not ee else "the orientation never changes"  # fmt: skip
        f = out.add(undetermined("state.rotation", why))
        sizes = {ROTATION_SIZES[cands[s].rotation] for s in mine}
        return f, None, None, sizes.pop() if len(sizes) == 1 else None
    rep_profile: dict[str, float] = {}
    for s, r in profile_by.items():
        rep = cands[s].rotation
        rep_profile[rep] = min(rep_profile.get(rep, math.inf), r)
    tie = _axis_tie(cands, profile_by) or _cyclic_tie(rep_profile)
    f = out.add(decide("state.rotation", rep_profile, tie=tie))
    unit_f = None
    new_pool = None
    if not f.determined and any(cands[s].unit == "deg" for s in mine):
        unit_f = out.add(
            undetermined("state.rotation_unit", "the state's rotation is undetermined")
        )
    if f.determined:
        units = {cands[s].unit: r for s, r in profile_by.items() if cands[s].rotation == f.value}
        if str(f.value).startswith("euler_") or f.value == "rotvec":
            unit_f = out.add(decide("state.rotation_unit", units))
        chosen = _chosen_state(cands, f, unit_f, at)
        if chosen is not None:
            new_pool = [h for h in pool if h.state in (None, chosen)]
        return f, unit_f, new_pool, ROTATION_SIZES[str(f.value)]
    best_r = min(profile_by.values())
    close = {ROTATION_SIZES[cands[s].rotation] for s, r in profile_by.items()
             if r <= MEDIUM_RATIO * max(best_r, RESIDUAL_FLOOR)}  # fmt: skip
    return f, unit_f, new_pool, close.pop() if len(close) == 1 else None


def _rotation_index(
    out: _Findings, position: Finding | None, rotation: Finding | None, size: int | None, S: int
) -> int | None:
    """The ``state.rotation_index`` finding: the column after the position block, when a
    reading of the columns there explains the data (its representation may still be open)."""
    if position is None:
        return None
    if not position.determined:
        out.add(undetermined("state.rotation_index", "the state's position block is undetermined"))
        return None
    at = int(position.value) + 3
    if size == 0 or rotation is None:
        out.add(stated("state.rotation_index", None, "none",
                       f"no rotation columns after the position ({_block_words(at - 3)})",
                       position.confidence))  # fmt: skip
        return None
    fits = rotation.determined or (
        rotation.winner_residual is not None and rotation.winner_residual <= MEDIUM_RESIDUAL
    )
    if not fits:
        out.add(undetermined("state.rotation_index",
                             f"no reading of the columns after the position block fits "
                             f"({rotation.value.reason})"))  # fmt: skip
        return None
    confidence = _weaker(position.confidence, rotation.confidence if rotation.determined else
                         "medium")  # fmt: skip
    out.add(stated("state.rotation_index", at, f"column {at}",
                   "the rotation follows the position block", confidence))  # fmt: skip
    return at


def _weaker(a: str, b: str) -> str:
    order = ("high", "medium", "low")
    return a if order.index(a) >= order.index(b) else b


def _axis_tie(cands: Sequence[StateCandidate], profile_by: dict[int, float]) -> str | None:
    best = min(profile_by, key=lambda s: profile_by[s])
    R = cands[best].R
    rel = np.swapaxes(R[:1], -1, -2) @ R
    from xembody.normalize.rotations import matrix_to_rotvec

    v = matrix_to_rotvec(rel)
    if np.max(np.linalg.norm(v, axis=1)) < 1e-6:
        return "the orientation never changes, so every representation reads it alike"
    sv = _spread(v)
    if sv[1] < 1e-2 * sv[0]:
        return "the rotations never leave one axis, where these representations agree"
    return None


def _spread(v: np.ndarray) -> np.ndarray:
    """The three singular values of rotation vectors ``v  # (N, 3)`` (zeros past ``N``)."""
    sv = np.linalg.svd(v, compute_uv=False) if len(v) else np.zeros(0)
    return np.pad(sv, (0, 3 - len(sv)))


def _cyclic_tie(profile: dict[Any, float]) -> str | None:
    """The reason when the values that fit alike are Euler sequences whose axes are one cyclic
    relabelling apart (``xyz``, ``yzx``, ``zxy``): base-frame motion alone cannot tell them."""
    tested = {v: r for v, r in profile.items() if math.isfinite(r)}
    if len(tested) < 2:
        return None
    best = min(tested.values())
    close = [str(v) for v, r in tested.items() if r <= MEDIUM_RATIO * max(best, RESIDUAL_FLOOR)]
    parts = [v.split("_") for v in close]
    if len(close) < 2 or not all(len(p) == 3 and p[0] == "euler" for p in parts):
        return None
    orders = {p[1] for p in parts}
    first = next(iter(orders))
    cycles = {first[i:] + first[:i] for i in range(3)}
    if orders <= cycles and len({p[2] for p in parts}) == 1:
        return (
            f"{', '.join(sorted(close))} are the same rotations with the axes relabelled "
            "cyclically, which base-frame motion cannot tell apart (joints with --robot can)"
        )
    return None


def _chosen_state(
    cands: Sequence[StateCandidate], rot: Finding | None, unit: Finding | None, at: int | None
) -> int | None:
    """The reading of the decided representation (and unit) at state column ``at``."""
    if rot is None or not rot.determined or at is None:
        return None
    for s, c in enumerate(cands):
        if (
            c.index == at
            and c.rotation == rot.value
            and (unit is None or not unit.determined or c.unit == unit.value)
        ):
            return s
    return None


def _fk_fits(sample: _Sample, cands: Sequence[StateCandidate]) -> dict[int, FrameFit]:
    assert sample.fk is not None and sample.state is not None
    start = _episode_start(sample.timeline)
    return {
        s: fit_frames(c.R, sample.state[:, int(c.index or 3) - 3 :][:, :3], sample.fk, start)
        for s, c in enumerate(cands)
    }


def _position_unit(
    sample: _Sample, fit: FrameFit | None, data: AuditData, fk: bool, position: int | None
) -> Finding:
    if not data.has_state or sample.state is None or sample.state.shape[1] < 3:
        return undetermined("state.position_unit", "no end-effector state")
    if position is None:
        return undetermined("state.position_unit", "the state's position block is undetermined")
    if fk and fit is None:
        return undetermined(
            "state.position_unit",
            "the state's rotation is undetermined, so forward kinematics cannot be fitted to it",
        )
    if fit is not None:
        for name, factor in LENGTH_UNITS.items():
            if abs(fit.unit / factor - 1) < 1e-2:
                return stated("state.position_unit", name, name,
                              f"forward kinematics: 1 data unit = {fit.unit:.6g} m")  # fmt: skip
        return undetermined(
            "state.position_unit", f"forward kinematics gives 1 data unit = {fit.unit:.6g} m"
        )
    radius = float(np.median(np.linalg.norm(sample.state[:, position : position + 3], axis=1)))
    ranges = {"m": (0.1, 2.0), "cm": (10.0, 200.0), "mm": (100.0, 2000.0)}
    fits = [u for u, (lo, hi) in ranges.items() if lo <= radius <= hi]
    if len(fits) == 1:
        return stated("state.position_unit", fits[0], fits[0],
                      f"assumed from the workspace: the TCP lies {radius:.3g} {fits[0]} from the "
                      "origin (no joints with a robot to check it)", "low")  # fmt: skip
    return undetermined(
        "state.position_unit",
        f"the TCP lies {radius:.3g} units from the origin, which fits "
        f"{' or '.join(fits) if fits else 'no usual unit'}; no joints with a robot (--robot) to "
        "measure it",
    )


#: The largest position residual, and uncertainty of the fitted offsets, of frames the audit
#: states (mm).
FRAME_MM = 1.0


def _frames_findings(
    out: _Findings, fit: FrameFit | None, sample: _Sample, data: AuditData, fk: bool = False
) -> tuple[Finding, Finding]:
    if fit is None:
        why = (
            "no joints with a registered robot (--robot) to fit the data's frames against "
            "forward kinematics"
        )
        if fk:
            why = "the state's rotation is undetermined, so forward kinematics cannot be fitted"
        if not data.has_state:
            why = "no end-effector state"
        return out.add(undetermined("state.base", why)), out.add(undetermined("state.tcp", why))
    located = not fit.offset_mm > FRAME_MM
    ok = fit.position_mm <= FRAME_MM and fit.rotation_deg <= 0.5 and fit.excited and located
    evidence = f"forward kinematics: residual {fit.position_mm:.3g} mm, {fit.rotation_deg:.3g} deg"
    if not ok:
        reason = f"the fit leaves {fit.position_mm:.3g} mm and {fit.rotation_deg:.3g} deg"
        if not fit.excited:
            reason = ("the orientation turns about one axis only, which leaves the frames' "
                      "rotation about it open")  # fmt: skip
        elif not located and fit.position_mm <= FRAME_MM and fit.rotation_deg <= 0.5:
            reason = (f"the data locate the frames' offsets only to {fit.offset_mm:.3g} mm (three "
                      "standard errors): the orientation turns too little for the residual "
                      f"{fit.position_mm:.3g} mm to separate the base's offset from the TCP's")  # fmt: skip
        return (
            out.add(undetermined("state.base", reason, evidence)),
            out.add(undetermined("state.tcp", reason, evidence)),
        )
    base = Transform.from_matrix(_tidy(fit.X))
    tcp = Transform.from_matrix(_tidy(fit.Y))
    return (
        out.add(Finding("state.base", base, _pose_words(base), "high", evidence)),
        out.add(Finding("state.tcp", tcp, _pose_words(tcp), "high", evidence)),
    )


def _tidy(T: np.ndarray) -> np.ndarray:
    """Entries within 1e-6 of 0 or +-1 snapped (an identity reads as one)."""
    out = np.array(T, dtype=np.float64)
    for v in (0.0, 1.0, -1.0):
        out[np.abs(out - v) < 1e-6] = v
    u, _, vt = np.linalg.svd(out[:3, :3])
    out[:3, :3] = u @ vt
    return out


def _pose_words(t: Transform) -> str:
    from xembody.normalize.rotations import quat_to_rotvec

    angle = float(np.degrees(np.linalg.norm(quat_to_rotvec(np.array(t.quaternion_xyzw)))))
    if np.allclose(t.translation, 0, atol=1e-4) and angle < 0.01:
        return "identity"
    xyz = ", ".join(f"{v * 1e3:.1f}" for v in t.translation)
    return f"({xyz}) mm, rotated {angle:.1f} deg"


def _quat_sign(sample: _Sample, rot: Finding | None, at: int | None) -> Finding:
    if rot is None or not rot.determined or not str(rot.value).startswith("quat_") or at is None:
        return undetermined("state.quat_sign", "the state's rotation is not a quaternion")
    assert sample.state is not None
    q = sample.state[:, at : at + 4]
    if rot.value == "quat_wxyz":
        q = np.roll(q, -1, axis=1)
    holds = {
        "hemisphere": bool(np.all(q @ Q_REF_XYZW >= -1e-6)),
        "w_nonneg": bool(np.all(q[:, 3] >= -1e-6)),
    }
    a, b = _episode_pairs(sample.timeline)
    flips = int(np.sum(np.sum(q[a] * q[b], axis=1) < 0))
    evidence = f"{flips} sign changes between consecutive steps"
    rules = [k for k, v in holds.items() if v]
    if len(rules) == 1:
        return stated("state.quat_sign", rules[0], rules[0], evidence)
    if not rules and flips == 0:
        return stated("state.quat_sign", "continuous", "continuous", evidence)
    reason = (
        "both the hemisphere and the w >= 0 rule hold on this data"
        if rules
        else "neither sign rule holds and the sign jumps"
    )
    return undetermined("state.quat_sign", reason, evidence)


def _episode_pairs(timeline: Timeline) -> tuple[np.ndarray, np.ndarray]:
    return timeline.transitions


def _translation(
    pool: list[Hypothesis], best: Hypothesis, sample: _Sample, unit: Finding
) -> Finding:
    fit = best.translation_fit
    if fit is None or not math.isfinite(best.r_translation):
        return undetermined("action.translation", "the position never moves")
    rows, target = _translation_target(best, sample)
    stored = sample.action[rows, int(best.translation_index or 0) :][:, :3]
    factor = LENGTH_UNITS[str(unit.value)] if unit.determined else None
    spread = float(np.sqrt(np.mean(np.sum((target - target.mean(0)) ** 2, axis=1))))
    if factor is None:
        alpha = fit.alpha
        words = ", ".join(f"{a:.6g}" for a in alpha)
        return undetermined(
            "action.translation",
            f"one action unit is [{words}] state units, and the state's position unit is "
            "undetermined",
        )
    labels: dict[Any, float] = {}
    base_unit, scaling, words = _classify_scale(
        fit.alpha * factor, fit.beta * factor, spread * factor, stored, LENGTH_UNITS,
        tolerance=TRACKED_TOLERANCE if best.tracking else UNIT_TOLERANCE,
    )  # fmt: skip
    labels[(base_unit, scaling, words)] = fit.residual
    if best.tracking:  # single-step alternatives say nothing about a tracked command
        if (
            words.startswith("gain")
            or scaling.normalization not in ("none", "fixed")
            or (len(set(scaling.scale)) > 1)
        ):
            return undetermined(
                "action.translation",
                f"the tracked commands' gains differ per dimension ({_vec(fit.alpha * factor)} "
                "m per action unit)",
            )
        return Finding("action.translation", (base_unit, scaling, words), words, "medium",
                       f"steady-state gain of a filter fit, residual {fmt(fit.residual)}",
                       fit.residual)  # fmt: skip
    for name, f in LENGTH_UNITS.items():
        alt = affine_residual(stored, target * factor, min_variation=0.0, affine=False,
                              alpha0=np.full(3, f))  # fmt: skip
        key = (name, Scaling(), name)
        if key[2] != words:
            labels[key] = min(labels.get(key, math.inf), alt.residual)
    return decide("action.translation", labels, name=lambda k: k[2])


def _translation_target(h: Hypothesis, sample: _Sample) -> tuple[np.ndarray, np.ndarray]:
    assert sample.state is not None or sample.fk is not None
    if sample.state is not None:
        at = int(h.position_index or 0)
        p = sample.state[:, at : at + 3]
    else:
        p = sample.fk[:, :3, 3]  # type: ignore[index]
    if h.kind == "ee_absolute":
        rows, poses = sample.timeline.absolute(h.lag)
        return rows, p[poses]
    rows, tr = sample.timeline.delta(h.lag)
    a, b = sample.timeline.transitions
    return rows, p[b[tr]] - p[a[tr]]


def _action_rotation(
    pool: list[Hypothesis], sample: _Sample, cands: Sequence[StateCandidate], best: Hypothesis
) -> Finding:
    tested = [h for h in pool if h.rotation is not None and math.isfinite(h.r_rotation)]
    if not tested:
        width = sample.action.shape[1] - int(best.translation_index or 0) - 3
        why = (
            "the rotation never moves"
            if width >= 3 and cands
            else "no rotation columns after the translation"
            if width < 3
            else "the state has no rotation to test the action's against"
        )
        return undetermined("action.rotation", why)
    tie = None
    if best.state is not None and best.kind == "ee_delta":
        tie = _delta_axis_tie(cands[best.state].R, sample, best)
    profile = _profile(tested, lambda h: h.rotation)
    return decide("action.rotation", profile, tie=tie or _cyclic_tie(profile))


def _delta_axis_tie(R: np.ndarray, sample: _Sample, h: Hypothesis) -> str | None:
    from xembody.normalize.rotations import matrix_to_rotvec

    a, b = sample.timeline.transitions
    sv = _spread(matrix_to_rotvec(R[b] @ np.swapaxes(R[a], -1, -2)))
    if sv[0] < 1e-6:
        return "the rotation never moves"
    if sv[1] < 1e-2 * sv[0]:
        return "the rotations never leave one axis, where these representations agree"
    if sv[2] < 1e-3 * sv[0]:
        return "the rotations stay in one plane, where these representations agree"
    return None


def _rotation_scale(
    pool: list[Hypothesis], rot: Finding, best: Hypothesis, sample: _Sample
) -> Finding:
    if not rot.determined:
        return undetermined("action.rotation_scale", "the action's rotation is undetermined")
    rep = str(rot.value)
    labels: dict[Any, float] = {}
    for h in pool:
        if h.rotation != rep or not math.isfinite(h.r_rotation) or h.pruned:
            continue
        if h.rotation_unit in ANGLE_UNITS:
            key: Any = (h.rotation_unit, Scaling(), h.rotation_unit)
        elif h.rotation_unit == "rad" or h.rotation_unit is None:
            key = ("rad", Scaling(), "as stored")
        else:
            assert h.rotation_fit is not None
            rows, _ = sample.timeline.delta(h.lag)
            stored = sample.action[rows, int(h.rotation_index or 3) :][:, :3]
            key = _classify_scale(h.rotation_fit.alpha, h.rotation_fit.beta, 1.0, stored,
                                  ANGLE_UNITS)  # fmt: skip
        labels[key] = min(labels.get(key, math.inf), h.residual)
    if ROTATION_SIZES[rep] != 3:
        return stated("action.rotation_scale", ("rad", Scaling(), "as stored"), "as stored",
                      f"{rep} holds no angles", rot.confidence)  # fmt: skip
    return decide("action.rotation_scale", labels, name=lambda k: k[2])


def _used_action_columns(best: Hypothesis | None, kind: str | None, sample: _Sample) -> set[int]:
    """The action columns the decided motion explains (none while the kind is undetermined:
    every column is then a gripper candidate, judged by the fingers)."""
    if best is None or kind is None:
        return set()
    used: set[int] = set()
    if best.translation_index is not None and kind in ("ee_delta", "ee_absolute"):
        used |= set(range(best.translation_index, best.translation_index + 3))
        if best.rotation is not None and best.rotation_index is not None:
            used |= set(
                range(best.rotation_index, best.rotation_index + ROTATION_SIZES[best.rotation])
            )
    if best.joints_index is not None and sample.joints is not None:
        n = best.joints_fit.alpha.shape[0] if best.joints_fit is not None else 0
        used |= set(range(best.joints_index, best.joints_index + n))
    return used


@dataclass(frozen=True)
class _Grip:
    state: GripperEncoding
    action: GripperEncoding


def _gripper(
    out: _Findings,
    sample: _Sample,
    used_action: set[int],
    used_state: set[int] | None,
    data: AuditData,
) -> _Grip:
    tl = sample.timeline
    A = sample.action
    free = [c for c in range(A.shape[1]) if c not in used_action and np.ptp(A[:, c]) > 0]
    S = sample.state.shape[1] if sample.state is not None else 0
    if used_state is None:
        why = "the state's layout is undetermined, so which columns are neither position nor rotation is too"
        for name in ("index", "range", "polarity"):
            out.add(undetermined(f"state.gripper.{name}", why))
        used_state = set(range(S))
        state_undetermined = True
    else:
        state_undetermined = False
    state_free = [c for c in range(S) if c not in used_state and np.ptp(sample.state[:, c]) > 0]  # type: ignore[index]
    physical = sample.gripper_width / OPENING_SCALE_M if sample.gripper_width is not None else None

    # the state's gripper column
    state_enc = GripperEncoding(None)
    state_ref: np.ndarray | None = None
    if state_free:
        assert sample.state is not None
        if physical is not None and np.ptp(physical) > 1e-4:
            fits = {c: _line_residual(physical, sample.state[:, c]) for c in state_free}
            col_f = out.add(decide("state.gripper.index", fits, name=lambda c: f"column {c}"))
            if col_f.determined:
                c = int(col_f.value)
                v = sample.state[:, c]
                slope, icpt = _line(physical, v)
                lo, hi = (_tidy_number(x) for x in sorted((icpt, icpt + slope)))
                sense = "open_high" if slope > 0 else "closed_high"
                ev = f"against the finger gap by forward kinematics: {col_f.evidence}"
                out.add(Finding("state.gripper.range", (lo, hi), named_range(lo, hi), "high", ev))
                out.add(Finding("state.gripper.polarity", sense, sense, "high", ev))
                state_enc = GripperEncoding(c, (lo, hi), sense)
                state_ref = v
        else:
            col_f = out.add(_state_gripper_by_command(sample, state_free, free))
            if col_f.determined:
                c = int(col_f.value)
                why = ("no gripper joints of a registered robot to tell open from closed, or "
                       "the gripper's scale")  # fmt: skip
                out.add(undetermined("state.gripper.range", why))
                out.add(undetermined("state.gripper.polarity", why))
                state_enc = GripperEncoding(c, Undetermined(why), Undetermined(why))
                state_ref = sample.state[:, c]
            else:
                state_enc = _undetermined_gripper(col_f.value.reason)
    elif data.has_state and state_undetermined:
        state_enc = _undetermined_gripper("the state's layout is undetermined")
    elif data.has_state:
        constant = [c for c in range(S) if c not in used_state]
        if constant:
            why = (f"state column(s) {constant} never change: a gripper that never moves cannot "
                   "be told from a constant column")  # fmt: skip
            out.add(undetermined("state.gripper.index", why))
            state_enc = _undetermined_gripper(why)
        else:
            out.add(stated("state.gripper.index", None, "none",
                           "every state column is position or rotation", "medium"))  # fmt: skip

    # the action's gripper column
    reference = physical if physical is not None and np.ptp(physical) > 1e-4 else state_ref
    polar = physical is not None and reference is physical
    if state_ref is not None and reference is state_ref and state_enc.polarity in (
        "open_high", "closed_high"
    ):  # fmt: skip
        polar = True
        if state_enc.polarity == "closed_high":
            reference = -state_ref
    if not free:
        constant = [c for c in range(A.shape[1]) if c not in used_action]
        if constant:
            why = (f"action column(s) {constant} never change: a gripper command that never "
                   "changes cannot be told from a constant column")  # fmt: skip
            index: Any = Undetermined(why)
            out.add(undetermined("action.gripper.index", why))
            for name in ("mode", "polarity", "range"):
                out.add(undetermined(f"action.gripper.{name}", why))
            return _Grip(state_enc, GripperEncoding(index, Undetermined(why), Undetermined(why),
                                                    Undetermined(why)))  # fmt: skip
        out.add(stated("action.gripper.index", None, "none",
                       "every action column is claimed by the motion", "medium"))  # fmt: skip
        return _Grip(state_enc, GripperEncoding(None))
    if reference is None:
        why = "no gripper state or gripper joints to test the action's gripper against"
        index = Undetermined(why)
        if len(free) == 1 and used_action:
            index = free[0]
            out.add(stated("action.gripper.index", index, f"column {index}",
                           "the one action column the motion does not explain (not tested: no "
                           "gripper state)", "low"))  # fmt: skip
        else:
            out.add(undetermined("action.gripper.index", why))
        for name in ("mode", "polarity", "range"):
            out.add(undetermined(f"action.gripper.{name}", why))
        return _Grip(state_enc, GripperEncoding(index, Undetermined(why), Undetermined(why),
                                                Undetermined(why)))  # fmt: skip
    ref = _split(reference, tl)
    columns = {c: _split(A[:, c], tl) for c in free}
    tests = _usable(gripper_tests(columns, ref), A)
    if not any(np.isfinite(t.residual()) for t in tests):
        why = "the gripper never opens or closes"
        out.add(undetermined("action.gripper.index", why))
        for name in ("mode", "polarity", "range"):
            out.add(undetermined(f"action.gripper.{name}", why))
        return _Grip(state_enc, GripperEncoding(Undetermined(why), Undetermined(why),
                                                Undetermined(why), Undetermined(why)))  # fmt: skip
    col_f = out.add(decide("action.gripper.index", _min_by(tests, lambda t: t.column, None),
                           name=lambda c: f"column {c}"))  # fmt: skip
    if not col_f.determined:
        why = "the gripper column is undetermined"
        for name in ("mode", "polarity", "range"):
            out.add(undetermined(f"action.gripper.{name}", why))
        return _Grip(state_enc, GripperEncoding(col_f.value, Undetermined(why),
                                                Undetermined(why), Undetermined(why)))  # fmt: skip
    c = int(col_f.value)
    mine = [t for t in tests if t.column == c]
    mode_f = out.add(decide("action.gripper.mode", _min_by(mine, lambda t: t.mode, None)))
    v = A[:, c]
    mode = mode_f.value if mode_f.determined else None
    polarity: Any = None
    if mode == "toggle":
        polarity = "open_high"
        out.add(stated("action.gripper.polarity", polarity, "none (a toggle)",
                       "a toggle has no polarity", mode_f.confidence))  # fmt: skip
    elif mode is not None and polar:
        t_mode = next(t for t in mine if t.mode == mode)
        pol_f = out.add(decide("action.gripper.polarity", t_mode.against, name=_polarity_words))
        polarity = pol_f.value
    elif mode is not None:
        t_mode = next(t for t in mine if t.mode == mode)
        same = t_mode.against["open_high"] < t_mode.against["closed_high"]
        polarity = Undetermined(
            f"no physical reference for open and closed (no gripper joints of a registered "
            f"robot); the command moves {'with' if same else 'against'} state column "
            f"{_state_col(state_enc)}"
        )
        out.add(undetermined("action.gripper.polarity", polarity.reason))
    else:
        polarity = Undetermined("the gripper's mode is undetermined")
        out.add(undetermined("action.gripper.polarity", polarity.reason))
    lo, hi = float(np.min(v)), float(np.max(v))
    if mode in ("delta", "toggle"):
        lo, hi = 0.0, float(np.max(np.abs(v)))
    levels = np.unique(np.round(v, 6))
    binary = mode == "absolute" and len(levels) == 2
    range_words = named_range(lo, hi)
    range_f = out.add(stated(
        "action.gripper.range", (lo, hi), range_words,
        f"{'two levels' if binary else 'observed minimum and maximum'} over the data"
        + ("" if binary or mode != "absolute" else " (the fingers may never reach the ends)"),
        "high" if binary else "medium",
    )) if mode is not None else out.add(undetermined("action.gripper.range",
                                                     "the gripper's mode is undetermined"))  # fmt: skip
    return _Grip(
        state_enc,
        GripperEncoding(c, range_f.value, polarity, mode if mode is not None else mode_f.value),
    )


def _state_gripper_by_command(sample: _Sample, candidates: list[int], free: list[int]) -> Finding:
    """The ``state.gripper.index`` finding without a physical reference: among the state
    ``candidates`` (neither position nor rotation), the column whose whole motion answers a
    gripper command in one of the action columns ``free``
    (:func:`~xembody.interchange.audit.gripper.follows`, either polarity)."""
    assert sample.state is not None
    tl = sample.timeline
    if not free:
        return undetermined(
            "state.gripper.index",
            f"state columns {candidates} are neither position nor rotation, and no action column "
            "is left to command a gripper they could answer",
        )
    columns = {a: _split(sample.action[:, a], tl) for a in free}
    profile = {}
    for c in candidates:
        reference = _split(sample.state[:, c], tl)
        tests = _usable(gripper_tests(columns, reference, whole=True), sample.action)
        finite = [t.residual() for t in tests if np.isfinite(t.residual())]
        profile[c] = min(finite) if finite else float("nan")
    f = decide("state.gripper.index", profile, name=lambda c: f"column {c}",
               unexcited=f"no state column among {candidates} answers a change of an action "
                         "column (the gripper never opens or closes)")  # fmt: skip
    if not f.determined:
        return f
    return replace(f, evidence=f"the column whose motion answers the gripper command, {f.evidence}")


def _usable(tests: list[GripperTest], A: np.ndarray) -> list[GripperTest]:
    """The tests whose mode the column's values allow: a delta or toggle column is zero but on
    a few steps (:data:`SPARSE_FRACTION`), a toggle never negative and positive both."""
    out = []
    for t in tests:
        v = A[:, t.column]
        sparse = np.mean(np.abs(v) > 1e-6 * np.max(np.abs(v))) <= SPARSE_FRACTION
        mixed = np.min(v) < 0 < np.max(v)
        if not ((t.mode != "absolute" and not sparse) or (t.mode == "toggle" and mixed)):
            out.append(t)
    return out


def _undetermined_gripper(why: str) -> GripperEncoding:
    return GripperEncoding(Undetermined(why), Undetermined(why), Undetermined(why))


def _state_col(enc: GripperEncoding) -> str:
    return str(enc.index)


def _polarity_words(p: str) -> str:
    return "1 = open (open_high)" if p == "open_high" else "1 = closed (closed_high)"


def _line_residual(x: np.ndarray, y: np.ndarray) -> float:
    """RMS distance of ``y`` from its best line in ``x``, over ``y``'s spread."""
    slope, icpt = _line(x, y)
    spread = float(np.std(y))
    return float(np.sqrt(np.mean((y - (icpt + slope * x)) ** 2)) / spread) if spread else math.inf


def _line(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    slope, icpt = np.polyfit(x, y, 1)
    return float(slope), float(icpt)


def _min_by(tests: Sequence[GripperTest], key: Callable[[GripperTest], Any], polarity: Any
            ) -> dict[Any, float]:  # fmt: skip
    out: dict[Any, float] = {}
    for t in tests:
        k = key(t)
        out[k] = min(out.get(k, math.inf), t.residual(polarity))
    return out


# --- conventions ---------------------------------------------------------------------------------


def _value(f: Finding | None, default: Any, missing: str | None = None) -> Any:
    if f is None:
        return default if missing is None else Undetermined(missing)
    return f.value


def _pair(f: Finding | None, default: tuple[Any, Any]) -> tuple[Any, Any]:
    """``(unit, scaling)`` of a scale finding (both undetermined when it is)."""
    if f is None:
        return default
    if f.determined:
        return f.value[0], f.value[1]
    return f.value, f.value


def _conventions(
    data: AuditData, sample: _Sample, rate: Finding, kind_f: Finding, lag_f: Finding,
    frame_f: Finding | None, best: Hypothesis | None, trans: Finding | None, rot: Finding | None,
    rot_scale: Finding | None, state_rot: Finding | None, state_unit: Finding | None,
    pos_unit: Finding, quat: Finding, frames: tuple[Finding, Finding], grip: _Grip,
    position: Finding | None, rotation_at: int | None,
) -> Conventions:  # fmt: skip
    S = sample.state.shape[1] if sample.state is not None else 0
    A = sample.action.shape[1]
    if S >= 3:
        rep = _value(state_rot, "quat_xyzw", "no rotation")
        is_quat = str(rep).startswith("quat_")
        where = _value(position, 0, "no position block")
        no_rotation = Undetermined(
            "no rotation columns after the position"
            if isinstance(rep, Undetermined) and rotation_at is None
            else "the state's rotation is undetermined"
        )
        state = StateConventions(
            size=S,
            position_index=where,
            position_unit=pos_unit.value,
            rotation_index=rotation_at if rotation_at is not None else no_rotation,
            rotation=rep,
            rotation_unit=_value(state_unit, "rad")
            if is_determined(rep)
            else _value(state_unit, no_rotation),
            quat_sign=quat.value
            if is_quat
            else ("hemisphere" if is_determined(rep) else no_rotation),
            gripper=grip.state,
            base=frames[0].value,
            tcp=frames[1].value,
        )
    else:
        state = StateConventions(size=0, gripper=GripperEncoding(None))
    kind = kind_f.value
    ee = kind in ("ee_delta", "ee_absolute") and best is not None
    t_unit, t_scaling = _pair(trans, ("m", Scaling()))
    r_unit, r_scaling = _pair(rot_scale, ("rad", Scaling()))
    rotation: Any = "euler_xyz_extrinsic"
    rotation_index = 3
    if ee:
        assert best is not None
        rotation = rot.value if rot is not None else Undetermined("no rotation test")
        if best.rotation_index is not None:
            rotation_index = best.rotation_index
    g = grip.action
    action = ActionConventions(
        size=A,
        kind=kind,
        lag=lag_f.value,
        frame=_value(frame_f, "base") if kind == "ee_delta" else "base",
        translation_index=best.translation_index or 0 if ee and best is not None else 0,
        translation_unit=t_unit if ee else "m",
        translation_scaling=t_scaling if ee else Scaling(),
        rotation_index=rotation_index if ee else 0,
        rotation=rotation,
        rotation_unit=r_unit if ee else "rad",
        rotation_scaling=r_scaling if ee else Scaling(),
        joints_index=(best.joints_index or 0) if best is not None else 0,
        gripper=GripperEncoding(g.index, g.range, g.polarity, g.mode),
    )
    return Conventions(state=state, action=action, control_hz=rate.value)


__all__ = ["infer"]
