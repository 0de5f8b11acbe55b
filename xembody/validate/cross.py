"""Cross-embodiment checks: do the robots' data of one task agree in the common representation?

For each task with two or more robots, each robot is compared with the *other* robots pooled
(with two robots both are named: the data cannot tell which one is off). Dimensions a robot does
not command (registry ``action_mask`` false, e.g. a translation-only arm's rotation) are left out:

- ``cross.action_range``: robust translation span (q01..q99 of the stored dx, dy, dz, motion
  steps) within a factor 1.5 of the others' (warning otherwise).
- ``cross.action_sign``: a motion dimension with a clear sign (mean off zero) whose quantiles
  match the *mirror* of the others' (``-Q(1-p)``) far better than the others themselves, the two
  means having opposite signs: a likely sign error (error).
- ``cross.workspace``: the median TCP position at the grasp (first step the commanded opening
  drops below 0.5; the median TCP of the episode if it never does) lies within 0.1 m of the other
  robots' median (error otherwise: an offset base frame).
- ``cross.gripper_gap``: the physical finger gap at opening 0.5 per robot (from the config's width
  range) and the spread across robots (warning when the largest is > 1.5x the smallest).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator

import numpy as np

from xembody.validate.context import ACTION_DIMS, Context
from xembody.validate.episodes import EpisodeData
from xembody.validate.report import ALL, Finding, Severity, check

RANGE_FACTOR = 1.5
#: Spans (scaled units) below this are noise, not motion: not compared.
MIN_SPAN = 0.02
MIRROR_RATIO = 0.5  # d_mirror < MIRROR_RATIO * d_same ...
MIRROR_MIN_GAP = 0.2  # ... and d_same > MIRROR_MIN_GAP * the others' span
#: Only a dimension with a clear sign can be mirrored: |mean| >= 0.01 (0.5 mm or 5 mrad per
#: step) and >= 0.2 standard deviations, on both sides, with opposite signs.
MIN_MEAN = 0.01
OFF_CENTRE = 0.2
QUANTILES = np.linspace(0.05, 0.95, 19)
GRASP_DISTANCE = 0.1  # m
GAP_FACTOR = 1.5


def _by_task(ctx: Context) -> dict[str, dict[str, list[EpisodeData]]]:
    out: dict[str, dict[str, list[EpisodeData]]] = defaultdict(lambda: defaultdict(list))
    for name, episodes in ctx.episodes.items():
        for ep in episodes:
            out[ep.task][name].append(ep)
    return {t: dict(r) for t, r in sorted(out.items()) if len(r) >= 2}


def _motion(episodes: list[EpisodeData], mask: np.ndarray) -> np.ndarray:
    """Stored motion actions ``(N, 6)`` without each episode's final zero-motion step.

    Dimensions the robot does not command (``action_mask`` false) are NaN; rows with a
    non-finite commanded dimension are dropped.
    """
    parts = [ep.action[:-1, :6] for ep in episodes if ep.action is not None and ep.num_steps > 1]
    a = np.concatenate(parts).astype(np.float64) if parts else np.zeros((0, 6))
    a = a[np.all(np.isfinite(a[:, mask[:6]]), axis=1)]
    a[:, ~mask[:6]] = np.nan
    return a


def _column(a: np.ndarray, d: int) -> np.ndarray:
    x = a[:, d]
    return x[np.isfinite(x)]


def _motions(ctx: Context, robots: dict[str, list[EpisodeData]]) -> dict[str, np.ndarray]:
    return {r: _motion(eps, ctx.action_mask(r)) for r, eps in robots.items()}


def _against_others(
    ctx: Context, minimum: int
) -> Iterator[tuple[str, str, np.ndarray, np.ndarray]]:
    """``(task, robot, motion, others' motion)`` for each robot of a task shared with others,
    where both have at least ``minimum`` steps."""
    for task, robots in _by_task(ctx).items():
        motion = _motions(ctx, robots)
        for robot, a in motion.items():
            others = np.concatenate([m for r, m in motion.items() if r != robot])
            if len(a) >= minimum and len(others) >= minimum:
                yield task, robot, a, others


@check("cross.action_range", "action")
def check_action_range(ctx: Context) -> list[Finding]:
    """``cross.action_range``: translation spans within a factor 1.5 of the other robots'."""
    findings = []
    for task, robot, a, others in _against_others(ctx, 5):
        parts, flagged = [], []
        for d in range(3):
            x, y = _column(a, d), _column(others, d)
            if len(x) < 5 or len(y) < 5:
                continue  # not commanded by this robot or by all the others
            span = float(np.quantile(x, 0.99) - np.quantile(x, 0.01))
            ref = float(np.quantile(y, 0.99) - np.quantile(y, 0.01))
            parts.append(f"{ACTION_DIMS[d]} {span:.3f}/{ref:.3f}")
            if max(span, ref) < MIN_SPAN:
                continue
            ratio = span / max(ref, 1e-9)
            if ratio > RANGE_FACTOR or ratio < 1 / RANGE_FACTOR:
                flagged.append(f"{ACTION_DIMS[d]} span {span:.3f} vs {ref:.3f} ({ratio:.2f}x)")
        if flagged:
            summary = (
                f"task {task!r}: translation range differs from the other robots' by "
                f"more than {RANGE_FACTOR}x: " + "; ".join(flagged)
            )
            findings.append(Finding("cross.action_range", robot, "warning", summary, flagged))
        else:
            summary = f"task {task!r}: q01..q99 span (this/others) " + ", ".join(parts)
            findings.append(Finding("cross.action_range", robot, "info", summary, None))
    return findings


def mirror_distances(a: np.ndarray, ref: np.ndarray) -> tuple[float, float, float]:
    """``(d_same, d_mirror, ref_span)``: mean quantile distance of ``a`` to ``ref`` and of the
    mirrored ``-a`` to ``ref``, and the span of ``ref`` (q05..q95)."""
    qa, qr = np.quantile(a, QUANTILES), np.quantile(ref, QUANTILES)
    d_same = float(np.mean(np.abs(qa - qr)))
    d_mirror = float(np.mean(np.abs(-qa[::-1] - qr)))
    return d_same, d_mirror, float(qr[-1] - qr[0])


def _off_centre(x: np.ndarray) -> bool:
    """The distribution has a clear sign: ``|mean| >= MIN_MEAN`` and ``>= OFF_CENTRE * std``."""
    mean, std = float(np.mean(x)), float(np.std(x))
    return abs(mean) >= MIN_MEAN and abs(mean) >= OFF_CENTRE * std


@check("cross.action_sign", "action", "state")
def check_action_sign(ctx: Context) -> list[Finding]:
    """``cross.action_sign``: a dimension that is the mirror image of the other robots'."""
    findings = []
    for task, robot, a, others in _against_others(ctx, 10):
        flagged = []
        values = {}
        for d in range(6):
            x, y = _column(a, d), _column(others, d)
            if len(x) < 10 or len(y) < 10:
                continue  # not commanded by this robot or by all the others
            d_same, d_mirror, span = mirror_distances(x, y)
            values[ACTION_DIMS[d]] = [d_same, d_mirror]
            if (
                _off_centre(x)
                and _off_centre(y)
                and np.sign(x.mean()) != np.sign(y.mean())
                and d_mirror < MIRROR_RATIO * d_same
                and d_same > MIRROR_MIN_GAP * max(span, MIN_SPAN)
            ):
                flagged.append(
                    f"{ACTION_DIMS[d]} (mean {x.mean():+.3f} vs "
                    f"{y.mean():+.3f}; quantile distance {d_same:.3f}, "
                    f"mirrored {d_mirror:.3f})"
                )
        if flagged:
            summary = (
                f"task {task!r}: likely sign error, distribution mirrors the other "
                "robots': " + "; ".join(flagged)
            )
            findings.append(Finding("cross.action_sign", robot, "error", summary, values))
        else:
            summary = f"task {task!r}: no dimension mirrors the other robots'"
            findings.append(Finding("cross.action_sign", robot, "info", summary, values))
    return findings


def grasp_points(episodes: list[EpisodeData]) -> np.ndarray:
    """Per-episode TCP position ``(E, 3)`` at the first close command (or the median TCP)."""
    points = []
    for ep in episodes:
        if ep.state is None or ep.action is None or ep.num_steps == 0:
            continue
        p = ep.state[:, :3].astype(np.float64)
        g = ep.action[:, 6]
        closing = np.flatnonzero((g[1:] < 0.5) & (g[:-1] >= 0.5)) + 1
        point = p[closing[0]] if closing.size else np.median(p, axis=0)
        if np.all(np.isfinite(point)):
            points.append(point)
    return np.array(points).reshape(-1, 3)


#: simulator backend -> scene layout: a ``mujoco_urdf`` arm is mounted in robosuite's task scene
SCENE_OF_BACKEND: dict[str, str] = {"mujoco_urdf": "robosuite"}


def _scene(ctx: Context, robot: str) -> str:
    """The scene layout ``robot`` was recorded in (its simulator backend's), ``"?"`` if unknown."""
    config = ctx.configs.get(robot)
    if config is None or not config.simulator:
        return "?"
    return SCENE_OF_BACKEND.get(config.simulator.backend, config.simulator.backend)


@check("cross.workspace", "state")
def check_workspace(ctx: Context) -> list[Finding]:
    """``cross.workspace``: grasp positions of one task cluster across robots (< 0.1 m).

    Only robots of one scene layout are compared (same simulator backend): gymnasium-robotics'
    Fetch table sits 0.36 m below its arm mount, robosuite's tables a few cm below theirs.
    """
    findings = []
    for task, robots in _by_task(ctx).items():
        points = {r: grasp_points(eps) for r, eps in robots.items()}
        for robot, pts in points.items():
            same = [
                p for r, p in points.items() if r != robot and _scene(ctx, r) == _scene(ctx, robot)
            ]
            if not same:
                summary = (
                    f"task {task!r}: no other robot in the {_scene(ctx, robot)} scene; grasp "
                    "positions not compared (table and base pose differ between scenes)"
                )
                findings.append(
                    Finding(
                        "cross.workspace", robot, "info", summary, {"scene": _scene(ctx, robot)}
                    )
                )
                continue
            others = np.concatenate(same)
            if not len(pts) or not len(others):
                continue
            mine, ref = np.median(pts, axis=0), np.median(others, axis=0)
            dist = float(np.linalg.norm(mine - ref))
            fmt = lambda v: "(" + ", ".join(f"{x:+.3f}" for x in v) + ")"  # noqa: E731
            value = {"median": mine, "others": ref, "distance_m": dist}
            far = dist > GRASP_DISTANCE
            summary = (
                f"task {task!r}: median grasp TCP {fmt(mine)} m is {dist:.3f} m from the "
                f"other robots' {fmt(ref)}: offset base frame?"
                if far
                else f"task {task!r}: median grasp TCP {fmt(mine)} m, {dist:.3f} m from the "
                "other robots'"
            )
            severity: Severity = "error" if far else "info"
            findings.append(Finding("cross.workspace", robot, severity, summary, value))
    return findings


@check("cross.gripper_gap", "action", "state")
def check_gripper_gap(ctx: Context) -> list[Finding]:
    """``cross.gripper_gap``: finger gap at opening 0.5 per robot, and the spread."""
    from xembody.normalize.gripper import opening_to_width

    findings = []
    gaps = {}
    for name, _, config in ctx.registered():
        gap = float(opening_to_width(config.gripper, np.array(0.5)))
        gaps[name] = gap
        lo, hi = config.gripper.width_range
        summary = (
            f"opening 0.5 = {gap * 1000:.1f} mm (width range {lo * 1000:.1f}..{hi * 1000:.1f} mm)"
        )
        findings.append(Finding("cross.gripper_gap", name, "info", summary, gap))
    if len(gaps) >= 2:
        lo_gap, hi_gap = min(gaps.values()), max(gaps.values())
        spread = hi_gap - lo_gap
        ratio = hi_gap / lo_gap if lo_gap > 0 else float("inf")
        severity: Severity = "warning" if ratio > GAP_FACTOR else "info"
        summary = (
            f"gap at opening 0.5: {lo_gap * 1000:.1f}..{hi_gap * 1000:.1f} mm, spread "
            f"{spread * 1000:.1f} mm ({ratio:.2f}x)"
        )
        findings.append(
            Finding(
                "cross.gripper_gap", ALL, severity, summary, {"gaps_m": gaps, "spread_m": spread}
            )
        )
    return findings


CHECKS = (check_action_range, check_action_sign, check_workspace, check_gripper_gap)

__all__ = [
    "CHECKS",
    "check_action_range",
    "check_action_sign",
    "check_gripper_gap",
    "check_workspace",
    "grasp_points",
    "mirror_distances",
]
