"""The alignment report: how far apart two robots' demonstrations are in the common frame.

Pure numpy (and :func:`scipy.stats.wasserstein_distance`) on per-episode arrays, computed from the
training data before any policy is trained. Per robot, from ``observation/state`` ``(T, 8)``, the
first object's position in ``observation/object_state`` and the scaled ``action`` ``(T, 7)``, or
fewer rows: the diagnostic passes the training targets (``EpisodeArrays.targets``, the executed steps),
so the action distribution is the one the policies are fit to:

- **start pose**: the mean start TCP position and the mean start orientation (the sign-free
  quaternion mean: the principal eigenvector of ``sum q q^T``);
- **object-relative TCP offset** ``tcp - object`` at the start (step 0) and at the grasp, the first
  step whose commanded opening ``action[6]`` drops below 0.5: mean and std (mm);
- **action distribution**: mean and std per action dimension;
- **physical gripper gap** ``state[7]``: at the steps commanded fully open (``action[6] == 1``)
  before the grasp, and :data:`CLOSED_AFTER` steps after the grasp step (closed on the object);
- **drift while closing**: the TCP's and the object's height change (mm) from the grasp step to
  the first step commanded upward (:data:`LIFT_ABOVE`), the lift. Fingers that press the object
  into the table show here (the Robotiq linkages do), and an expert that follows the pressed
  object down shows as TCP drift: the demonstrations then teach "move down while closing", which
  a policy pooled with a gripper that does not press turns into a dive (docs/diagnostic.md,
  "What made pooling work");
- **tracking**: achieved TCP motion against the *commanded* motion: the lag (0..:data:`MAX_LAG`
  steps) that maximizes the correlation, and the least-squares gain and the correlation at that
  lag. xdemo's ``action`` is the achieved delta itself (docs/conventions.md), so the commanded
  motion comes from the native recordings (their ``common_action``, with the achieved TCP by
  URDF FK of ``joint_positions``): :func:`tracking_from_recordings`, ``xembody diagnose --raw``.
  Without recordings the tracking entries are NaN ("-").

Per pair of robots: start distance (mm, degrees), the distance between the mean offsets (mm), the
gap differences (mm), the relative gain difference, the lag difference, and the 1-D Wasserstein
distance of each action dimension relative to the pooled std of both robots' actions (at least
:data:`ACTION_STD_FLOOR`). The largest
misalignment is the quantity furthest beyond its tolerance (:class:`Tolerances`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from xembody._text import format_table
from xembody.errors import DatasetError
from xembody.normalize.rotations import hemisphere_quat_xyzw, quat_angle_between

#: the scaled common action: 1.0 = 0.05 m per step (docs/conventions.md)
TRANSLATION_BOUND_M = 0.05
#: a commanded opening below this is a close command (the grasp step)
CLOSE_BELOW = 0.5
#: the closed gap is read this many steps after the grasp step
CLOSED_AFTER = 8
#: the smallest std the action W1 is measured in: 0.02 scaled = 1 mm or 10 mrad per step
ACTION_STD_FLOOR = 0.02
#: a scaled dz above this (1 mm per step) after the grasp step ends the close (the lift begins)
LIFT_ABOVE = 0.02
#: lags tried by the tracking estimate (steps)
MAX_LAG = 5
ACTION_NAMES = ("dx", "dy", "dz", "droll", "dpitch", "dyaw", "gripper")
_NAN3 = (math.nan, math.nan, math.nan)


@dataclass(frozen=True)
class Tolerances:
    """What counts as aligned, per quantity (a pair beyond it is misaligned)."""

    start_mm: float = 5.0
    start_deg: float = 5.0
    offset_mm: float = 5.0  # start and grasp TCP-object offsets
    gap_mm: float = 3.0  # open and closed gripper gaps
    drift_mm: float = 2.0  # TCP and object height change while closing
    gain_rel: float = 0.10  # |gain_a / gain_b - 1|
    lag_steps: float = 1.0
    action_w1_std: float = 0.10  # Wasserstein-1 per action dimension / pooled std


@dataclass(frozen=True)
class RobotAlignment:
    """One robot's demonstrations, in the common frame (lengths in mm)."""

    robot: str
    episodes: int
    grasped_episodes: int  # episodes with a close command
    start_tcp_mm: tuple[float, ...]  # (3,) mean start TCP position
    start_quat_xyzw: tuple[float, ...]  # (4,) sign-free mean start orientation
    start_offset_mean_mm: tuple[float, ...]  # (3,) mean tcp - object at step 0
    start_offset_std_mm: tuple[float, ...]
    grasp_offset_mean_mm: tuple[float, ...]  # (3,) mean tcp - object at the grasp step (NaN: none)
    grasp_offset_std_mm: tuple[float, ...]
    open_gap_mm: float  # mean state[7] at steps commanded open (before the grasp)
    closed_gap_mm: float  # mean state[7] CLOSED_AFTER steps after the grasp (NaN: none)
    close_tcp_dz_mm: float  # mean TCP height change from the grasp step to the lift (NaN: none)
    close_object_dz_mm: float  # mean object height change over the same steps
    action_mean: tuple[float, ...]  # (7,)
    action_std: tuple[float, ...]  # (7,)
    gain: float  # least-squares achieved / commanded translation at the best lag
    correlation: float  # Pearson correlation of achieved and commanded at the best lag
    lag: int  # steps (0..MAX_LAG) that maximize the correlation


@dataclass(frozen=True)
class PairAlignment:
    """Two robots' misalignment (``a`` minus ``b`` where signed)."""

    a: str
    b: str
    start_mm: float
    start_deg: float
    start_offset_mm: float  # |mean offset a - mean offset b|
    grasp_offset_mm: float
    grasp_offset_diff_mm: tuple[float, ...]  # (3,) mean grasp offset a - b
    open_gap_mm: float  # |a - b|
    closed_gap_mm: float
    close_tcp_dz_mm: float  # |a - b|
    close_object_dz_mm: float  # |a - b|
    gain_rel: float  # |gain_a / gain_b - 1|
    lag_steps: int  # |lag_a - lag_b|
    action_w1: tuple[float, ...]  # (7,) Wasserstein-1 / pooled std, per action dimension


@dataclass(frozen=True)
class Misalignment:
    """One quantity of one pair, measured against its tolerance."""

    quantity: str
    a: str
    b: str
    value: float
    unit: str
    tolerance: float

    @property
    def excess(self) -> float:
        return self.value / self.tolerance if self.tolerance > 0 else math.inf

    def sentence(self) -> str:
        beyond = "beyond" if self.excess > 1 else "within"
        return (
            f"{self.quantity}, {self.a} vs {self.b}: {self.value:.3g} {self.unit} "
            f"({beyond} the tolerance {self.tolerance:g} {self.unit}, x{self.excess:.1f})"
        )


@dataclass(frozen=True)
class AlignmentReport:
    robots: tuple[RobotAlignment, ...]
    pairs: tuple[PairAlignment, ...]
    tolerances: Tolerances
    misalignments: tuple[Misalignment, ...]  # every (pair, quantity), largest excess first
    largest: str  # one sentence naming the largest misalignment

    def table(self) -> str:
        """The report as text: one row per robot, one row per pair, and the sentence."""
        t = self.tolerances

        def f(x: float, fmt: str = ".1f") -> str:
            return "-" if not math.isfinite(x) else format(x, fmt)

        def v(xs: Sequence[float]) -> str:
            return "(" + ", ".join(f(x, ".0f") for x in xs) + ")"

        robot_rows = [
            ["robot", "episodes", "start TCP mm", "start tcp-obj mm", "grasp tcp-obj mm (std)",
             "open gap mm", "closed gap mm", "close dz tcp/obj mm", "gain", "corr", "lag"],
        ]  # fmt: skip
        for r in self.robots:
            robot_rows.append(
                [
                    r.robot,
                    f"{r.episodes} ({r.grasped_episodes} grasp)",
                    v(r.start_tcp_mm),
                    v(r.start_offset_mean_mm),
                    f"{v(r.grasp_offset_mean_mm)} ± {v(r.grasp_offset_std_mm)}",
                    f(r.open_gap_mm),
                    f(r.closed_gap_mm),
                    f"{f(r.close_tcp_dz_mm)} / {f(r.close_object_dz_mm)}",
                    f(r.gain, ".2f"),
                    f(r.correlation, ".2f"),
                    str(r.lag),
                ]
            )
        pair_rows = [
            ["pair", f"start mm [{t.start_mm:g}]", f"start deg [{t.start_deg:g}]",
             f"start offset mm [{t.offset_mm:g}]", f"grasp offset mm [{t.offset_mm:g}]",
             f"open gap mm [{t.gap_mm:g}]", f"closed gap mm [{t.gap_mm:g}]",
             f"close dz tcp/obj mm [{t.drift_mm:g}]", f"gain [{100 * t.gain_rel:g}%]", f"lag [{t.lag_steps:g}]",
             f"action W1/std [{t.action_w1_std:g}]"],
        ]  # fmt: skip
        for p in self.pairs:
            worst = int(np.nanargmax(p.action_w1)) if np.isfinite(p.action_w1).any() else 0
            pair_rows.append(
                [
                    f"{p.a}-{p.b}",
                    f(p.start_mm),
                    f(p.start_deg),
                    f(p.start_offset_mm),
                    f(p.grasp_offset_mm),
                    f(p.open_gap_mm),
                    f(p.closed_gap_mm),
                    f"{f(p.close_tcp_dz_mm)} / {f(p.close_object_dz_mm)}",
                    f"{f(100 * p.gain_rel)}%",
                    str(p.lag_steps),
                    f"{f(p.action_w1[worst], '.2f')} ({ACTION_NAMES[worst]})",
                ]
            )
        lines = ["alignment of the training data (common frame; tolerance in brackets)"]
        lines += [*format_table(robot_rows), "", *format_table(pair_rows)]
        lines += ["", self.largest]
        return "\n".join(lines)


# ------------------------------------------------------------------------------ per robot
def grasp_step(action: np.ndarray, close_below: float = CLOSE_BELOW) -> int | None:
    """The first step whose commanded opening ``action[:, 6]`` is below ``close_below``."""
    idx = np.flatnonzero(np.asarray(action)[:, 6] < close_below)
    return int(idx[0]) if idx.size else None


def mean_quaternion(quats_xyzw: np.ndarray) -> np.ndarray:
    """Sign-free mean ``(4,)`` of unit quaternions ``(N, 4)``: the principal eigenvector of
    ``sum q q^T`` (q and -q count the same), returned with the state's sign rule
    (``q . q_ref >= 0``, docs/conventions.md)."""
    q = np.asarray(quats_xyzw, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    _, vecs = np.linalg.eigh(q.T @ q)
    return np.asarray(hemisphere_quat_xyzw(vecs[:, -1]))


def rotation_angle_deg(qa: np.ndarray, qb: np.ndarray) -> float:
    """Angle (degrees) of the rotation between two quaternions (xyzw, sign-free)."""
    return math.degrees(float(quat_angle_between(qa, qb)))


def tracking(
    states: Sequence[np.ndarray],
    actions: Sequence[np.ndarray],
    *,
    translation_bound: float = TRANSLATION_BOUND_M,
    max_lag: int = MAX_LAG,
) -> tuple[float, float, int]:
    """``(gain, correlation, lag)``: achieved ``state[t + 1 + lag] - state[t + lag]`` position
    against the commanded ``action[t, :3] * translation_bound``, pooled over episodes and axes."""
    best = (math.nan, -math.inf, 0)
    for lag in range(max_lag + 1):
        cs, ds = [], []
        for s, a in zip(states, actions, strict=True):
            d = np.diff(np.asarray(s, dtype=np.float64)[:, :3], axis=0)  # (T-1, 3)
            c = np.asarray(a, dtype=np.float64)[: len(d), :3] * translation_bound
            n = len(d) - lag
            if n > 0:
                cs.append(c[:n].ravel())
                ds.append(d[lag : lag + n].ravel())
        if not cs:
            continue
        c_all, d_all = np.concatenate(cs), np.concatenate(ds)
        cc = float(c_all @ c_all)
        if cc == 0 or c_all.size < 2 or np.std(d_all) == 0:
            continue
        gain = float(c_all @ d_all) / cc
        corr = float(np.corrcoef(c_all, d_all)[0, 1])
        if corr > best[1]:
            best = (gain, corr, lag)
    return best if math.isfinite(best[1]) else (math.nan, math.nan, 0)


def tracking_from_recordings(
    raw_dir: str, robot: str, *, max_episodes: int | None = None
) -> tuple[float, float, int]:
    """``(gain, correlation, lag)`` of ``robot``'s native recordings under ``raw_dir``: the TCP
    by URDF FK of ``joint_positions`` (an end-effector-only episode: its stored state) against
    the commanded ``common_action`` translation."""
    from xembody.collect.recording import list_recordings, read_header, read_recording
    from xembody.errors import DatasetError
    from xembody.normalize.state import tcp_poses
    from xembody.robots.registry import load_registry

    config = load_registry()[robot]
    positions, commanded = [], []
    for path in list_recordings(raw_dir):
        if read_header(path).robot != robot:
            continue
        for episode in read_recording(path, images=False, sim=False):
            if episode.state is not None:  # end-effector only: the stored TCP, no joints
                positions.append(episode.state[:, :3])
            else:
                positions.append(tcp_poses(config, episode.joint_positions)[:, :3, 3])
            commanded.append(episode.common_action)
            if max_episodes is not None and len(positions) >= max_episodes:
                break
    if not positions:
        raise DatasetError(f"{raw_dir}: no recordings of robot {robot!r} (--raw)")
    return tracking(positions, commanded)


def _mean_std_mm(rows: list[np.ndarray]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    if not rows:
        return _NAN3, _NAN3
    x = 1000.0 * np.stack(rows)
    return tuple(map(float, x.mean(0))), tuple(map(float, x.std(0)))


def robot_alignment(
    robot: str,
    states: Sequence[np.ndarray],
    object_positions: Sequence[np.ndarray],
    actions: Sequence[np.ndarray],
    *,
    translation_bound: float = TRANSLATION_BOUND_M,
    tracked: tuple[float, float, int] | None = None,
) -> RobotAlignment:
    """One robot's quantities from per-episode ``state (T, 8)``, the object's position ``(T, 3)``
    and ``action (T, 7)`` (see the module docstring); ``tracked`` = ``(gain, correlation, lag)``
    from the recordings (:func:`tracking_from_recordings`), NaN when None."""
    if not states or not len(states) == len(object_positions) == len(actions):
        raise DatasetError(
            f"{robot}: expected equally many (>0) states, object positions and actions, found "
            f"{len(states)}, {len(object_positions)}, {len(actions)}"
        )
    starts: list[np.ndarray] = []
    quats: list[np.ndarray] = []
    start_off: list[np.ndarray] = []
    grasp_off: list[np.ndarray] = []
    open_gap: list[float] = []
    closed_gap: list[float] = []
    tcp_dz: list[float] = []
    obj_dz: list[float] = []
    for s, o, a in zip(states, object_positions, actions, strict=True):
        s, o, a = (np.asarray(x, dtype=np.float64) for x in (s, o, a))
        starts.append(s[0, :3])
        quats.append(s[0, 3:7])
        start_off.append(s[0, :3] - o[0, :3])
        g = grasp_step(a)
        before = slice(0, len(a) if g is None else g)
        is_open = a[before, 6] >= 1.0 - 1e-6
        open_gap.extend(s[before, 7][is_open].tolist())
        if g is not None:
            grasp_off.append(s[g, :3] - o[g, :3])
            if g + CLOSED_AFTER < len(s):
                closed_gap.append(float(s[g + CLOSED_AFTER, 7]))
            rising = np.flatnonzero(a[g:, 2] > LIFT_ABOVE)
            if len(rising):  # the close: from the close command to the first upward command
                end = g + int(rising[0])
                tcp_dz.append(float(s[end, 2] - s[g, 2]))
                obj_dz.append(float(o[end, 2] - o[g, 2]))
    all_actions = np.concatenate([np.asarray(a, dtype=np.float64) for a in actions])
    so_mean, so_std = _mean_std_mm(start_off)
    go_mean, go_std = _mean_std_mm(grasp_off)
    gain, corr, lag = tracked if tracked is not None else (math.nan, math.nan, 0)
    return RobotAlignment(
        robot=robot,
        episodes=len(states),
        grasped_episodes=len(grasp_off),
        start_tcp_mm=tuple(map(float, 1000.0 * np.mean(starts, axis=0))),
        start_quat_xyzw=tuple(map(float, mean_quaternion(np.stack(quats)))),
        start_offset_mean_mm=so_mean,
        start_offset_std_mm=so_std,
        grasp_offset_mean_mm=go_mean,
        grasp_offset_std_mm=go_std,
        open_gap_mm=1000.0 * float(np.mean(open_gap)) if open_gap else math.nan,
        closed_gap_mm=1000.0 * float(np.mean(closed_gap)) if closed_gap else math.nan,
        close_tcp_dz_mm=1000.0 * float(np.mean(tcp_dz)) if tcp_dz else math.nan,
        close_object_dz_mm=1000.0 * float(np.mean(obj_dz)) if obj_dz else math.nan,
        action_mean=tuple(map(float, all_actions.mean(0))),
        action_std=tuple(map(float, all_actions.std(0))),
        gain=gain,
        correlation=corr,
        lag=lag,
    )


# --------------------------------------------------------------------------------- pairs
def relative_w1(a: np.ndarray, b: np.ndarray, floor: float = ACTION_STD_FLOOR) -> np.ndarray:
    """Wasserstein-1 distance per column of ``a (N, D)`` and ``b (M, D)``, divided by the pooled
    std of that column or ``floor``, whichever is larger (0 where both are the same constant).

    The floor keeps a dimension that barely moves from ranking first: a rotation dimension with
    a 3 mrad std would otherwise call a 1 mrad shift "0.35 std"."""
    from scipy.stats import wasserstein_distance

    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    out = np.zeros(a.shape[1])
    for k in range(a.shape[1]):
        w = float(wasserstein_distance(a[:, k], b[:, k]))
        std = float(np.concatenate([a[:, k], b[:, k]]).std())
        out[k] = 0.0 if w <= 1e-12 else w / max(std, floor, 1e-12)
    return out


def _dist(x: Sequence[float], y: Sequence[float]) -> float:
    return float(np.linalg.norm(np.subtract(x, y)))


def pair_alignment(
    a: RobotAlignment, b: RobotAlignment, actions_a: np.ndarray, actions_b: np.ndarray
) -> PairAlignment:
    """Compare two robots; ``actions_*`` are all their actions ``(N, 7)`` (for the W1 distance)."""
    return PairAlignment(
        a=a.robot,
        b=b.robot,
        start_mm=_dist(a.start_tcp_mm, b.start_tcp_mm),
        start_deg=rotation_angle_deg(np.array(a.start_quat_xyzw), np.array(b.start_quat_xyzw)),
        start_offset_mm=_dist(a.start_offset_mean_mm, b.start_offset_mean_mm),
        grasp_offset_mm=_dist(a.grasp_offset_mean_mm, b.grasp_offset_mean_mm),
        grasp_offset_diff_mm=tuple(
            float(x) for x in np.subtract(a.grasp_offset_mean_mm, b.grasp_offset_mean_mm)
        ),
        open_gap_mm=abs(a.open_gap_mm - b.open_gap_mm),
        closed_gap_mm=abs(a.closed_gap_mm - b.closed_gap_mm),
        close_tcp_dz_mm=abs(a.close_tcp_dz_mm - b.close_tcp_dz_mm),
        close_object_dz_mm=abs(a.close_object_dz_mm - b.close_object_dz_mm),
        gain_rel=abs(a.gain / b.gain - 1.0) if b.gain else math.inf,
        lag_steps=abs(a.lag - b.lag),
        action_w1=tuple(map(float, relative_w1(actions_a, actions_b))),
    )


def misalignments(pair: PairAlignment, tol: Tolerances) -> list[Misalignment]:
    """Every quantity of ``pair`` against its tolerance (NaN quantities left out)."""
    a, b = pair.a, pair.b
    items = [
        Misalignment("start TCP position", a, b, pair.start_mm, "mm", tol.start_mm),
        Misalignment("start TCP rotation", a, b, pair.start_deg, "deg", tol.start_deg),
        Misalignment("TCP-object offset at the start", a, b, pair.start_offset_mm, "mm",
                     tol.offset_mm),
        Misalignment("TCP-object offset at the grasp", a, b, pair.grasp_offset_mm, "mm",
                     tol.offset_mm),
        Misalignment("open gripper gap", a, b, pair.open_gap_mm, "mm", tol.gap_mm),
        Misalignment(f"closed gripper gap ({CLOSED_AFTER} steps after closing)", a, b,
                     pair.closed_gap_mm, "mm", tol.gap_mm),
        Misalignment("TCP height drift while closing", a, b, pair.close_tcp_dz_mm, "mm",
                     tol.drift_mm),
        Misalignment("object pressed down while closing", a, b,
                     pair.close_object_dz_mm, "mm", tol.drift_mm),
        Misalignment("tracking gain", a, b, 100 * pair.gain_rel, "%", 100 * tol.gain_rel),
        Misalignment("tracking lag", a, b, float(pair.lag_steps), "steps", tol.lag_steps),
    ]  # fmt: skip
    items += [
        Misalignment(f"{name} action distribution (W1)", a, b, w, "std", tol.action_w1_std)
        for name, w in zip(ACTION_NAMES, pair.action_w1, strict=True)
    ]
    return [m for m in items if math.isfinite(m.value)]


def largest_sentence(ranked: Sequence[Misalignment]) -> str:
    if not ranked:
        return "largest misalignment: none measurable (no pair of robots with comparable data)"
    top = ranked[0]
    if top.excess <= 1.0:
        return f"no misalignment beyond tolerance; the largest: {top.sentence()}"
    return f"largest misalignment: {top.sentence()}"


def alignment_report(
    episodes: Mapping[str, tuple[Sequence[np.ndarray], Sequence[np.ndarray], Sequence[np.ndarray]]],
    *,
    tolerances: Tolerances | None = None,
    translation_bound: float = TRANSLATION_BOUND_M,
    tracked: Mapping[str, tuple[float, float, int]] | None = None,
) -> AlignmentReport:
    """The report for ``{robot: (states, object_positions, actions)}`` (per-episode arrays), every
    pair in the mapping's order; ``tracked``: per robot ``(gain, correlation, lag)`` from the
    recordings (:func:`tracking_from_recordings`)."""
    tol = tolerances or Tolerances()
    robots = [
        robot_alignment(
            r,
            s,
            o,
            a,
            translation_bound=translation_bound,
            tracked=None if tracked is None else tracked.get(r),
        )
        for r, (s, o, a) in episodes.items()
    ]
    flat = {r: np.concatenate([np.asarray(x) for x in v[2]]) for r, v in episodes.items()}
    pairs = [
        pair_alignment(ra, rb, flat[ra.robot], flat[rb.robot])
        for i, ra in enumerate(robots)
        for rb in robots[i + 1 :]
    ]
    ranked = sorted(
        (m for p in pairs for m in misalignments(p, tol)), key=lambda m: m.excess, reverse=True
    )
    return AlignmentReport(
        tuple(robots), tuple(pairs), tol, tuple(ranked), largest_sentence(ranked)
    )


__all__ = [
    "ACTION_NAMES",
    "CLOSED_AFTER",
    "CLOSE_BELOW",
    "AlignmentReport",
    "Misalignment",
    "PairAlignment",
    "RobotAlignment",
    "Tolerances",
    "alignment_report",
    "grasp_step",
    "mean_quaternion",
    "pair_alignment",
    "relative_w1",
    "robot_alignment",
    "rotation_angle_deg",
    "tracking",
    "tracking_from_recordings",
]
