"""Number checks: finiteness, stored action range, clipping, gripper range, quaternions.

Check ids: ``numbers.finite`` (no NaN/Inf in any numeric feature), ``numbers.action_range``
(stored motion in [-1, 1]; saturated counts), ``numbers.clipping`` (the unclipped action,
recomputed from ``joint_state`` through FK and the fixed bounds: entries beyond +-1 were clipped,
beyond +-2 are outliers), ``numbers.gripper`` (commanded opening in [0, 1], finger width inside the
config's ``width_range``) and ``numbers.quaternion`` (unit norm; the sign rule the dataset
declares: ``q . q_ref >= 0`` since xdemo 2.0.0, ``qw >= 0`` before; a sign change between
consecutive steps, ``q_t . q_(t+1) < 0``, is an error).
"""

from __future__ import annotations

import numpy as np

from xembody.validate.context import ACTION_BOUNDS, ACTION_DIMS, Context, without_joints
from xembody.validate.report import ALL, Finding, check

#: |norm - 1| above this is not a unit quaternion (state is float32).
QUAT_NORM_TOL = 1e-4
#: q . q_ref (or qw) below this is a sign-convention violation (float32 rounding around 0 allowed).
QW_TOL = -1e-6
#: Scaled magnitude before clipping that counts as an outlier (docs/conventions.md, "7-D action": beyond +-2).
OUTLIER = 2.0
#: A dimension clipped on more than this fraction of steps gets a warning.
CLIPPED_WARN_FRACTION = 0.05
#: the pad gap under contact and finger dynamics runs past the free-space range by up to ~0.3 mm
WIDTH_TOL = 1e-3


def _first(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask.reshape(mask.shape[0], -1).any(axis=1))[0])


@check("numbers.finite", "state")
def check_finite(ctx: Context) -> list[Finding]:
    """``numbers.finite``: NaN / Inf in any numeric step feature."""
    findings = []
    fields = ("action", "state", "joint_state", "reward", "discount", "timestamp")
    for name, episodes in ctx.episodes.items():
        problems: dict[str, list[str]] = {}
        counts: dict[str, int] = {}
        for ep in episodes:
            for key in fields:
                arr = getattr(ep, key)
                if arr is None:
                    continue
                bad = ~np.isfinite(arr)
                if bad.any():
                    counts[key] = counts.get(key, 0) + int(bad.reshape(len(arr), -1).any(1).sum())
                    problems.setdefault(key, []).append(ep.where(_first(bad)))
            for key in ("raw_action", "object_state"):
                ok = ep.steps.get(f"{key}_finite")
                if ok is not None and not np.all(ok):
                    counts[key] = counts.get(key, 0) + int(np.sum(~ok))
                    problems.setdefault(key, []).append(ep.where(int(np.flatnonzero(~ok)[0])))
        for key, where in problems.items():
            summary = f"{key}: NaN/Inf on {counts[key]} step(s), first at {where[0]}"
            findings.append(Finding("numbers.finite", name, "error", summary, counts[key]))
        if not problems:
            steps = sum(ep.num_steps for ep in episodes)
            findings.append(
                Finding("numbers.finite", name, "info", f"all {steps} steps finite", steps)
            )
    return findings


@check("numbers.action_range", "action")
def check_action_range(ctx: Context) -> list[Finding]:
    """``numbers.action_range``: stored motion in [-1, 1] (saturated counts reported)."""
    findings = []
    for name, episodes in ctx.episodes.items():
        acts = [ep.action for ep in episodes if ep.action is not None and ep.action.ndim == 2]
        if not acts:
            continue
        a = np.concatenate(acts)[:, :6]
        finite = np.where(np.isfinite(a), a, 0.0)
        outside = np.abs(finite) > 1.0 + 1e-6
        saturated = np.isclose(np.abs(finite), 1.0, atol=1e-6)
        bad = bool(outside.any())
        per = (outside if bad else saturated).sum(0)
        dims = ", ".join(f"{d}={n}" for d, n in zip(ACTION_DIMS, per, strict=False) if n)
        message = (
            f"stored action outside [-1, 1] (not clipped): {dims}; max |a| = "
            f"{np.abs(finite).max():.3g}"
            if bad
            else "motion in [-1, 1]; saturated at +-1: " + (dims or "none")
        )
        findings.append(
            Finding("numbers.action_range", name, "error" if bad else "info", message, per)
        )
    return findings


@check("numbers.clipping", "action", "joint_state")
def check_clipping(ctx: Context) -> list[Finding]:
    """``numbers.clipping``: clipped (> 1) and outlier (> 2) counts of the recomputed action."""
    findings = []
    total = np.zeros(7, dtype=np.int64)
    complete = True
    for name, episodes in ctx.episodes.items():
        raws = [ctx.recomputed[ep.episode_id] for ep in episodes if ep.episode_id in ctx.recomputed]
        complete &= len(raws) == len(episodes)
        if not raws:
            continue
        scaled = np.concatenate(raws) / ACTION_BOUNDS
        # dimensions the robot does not command are not counted (as in the builder's metadata)
        motion = np.abs(scaled[:, :6]) * ctx.action_mask(name)[:6]
        clipped = np.zeros(7, dtype=np.int64)
        clipped[:6] = (motion > 1.0).sum(0)
        outliers = (motion > OUTLIER).sum(0)
        total += clipped
        steps = scaled.shape[0]
        value = {
            "clipped": clipped[:6],
            "outliers": outliers,
            "steps": steps,
            "max_abs": motion.max(0),
        }
        if outliers.any():
            dims = ", ".join(
                f"{d}={n} (max {m:.2f})"
                for d, n, m in zip(ACTION_DIMS, outliers, motion.max(0), strict=False)
                if n
            )
            summary = f"actions beyond +-{OUTLIER:g} before clipping: {dims} of {steps} steps"
            findings.append(Finding("numbers.clipping", name, "warning", summary, value))
        heavy = clipped[:6] > CLIPPED_WARN_FRACTION * steps
        if heavy.any():
            dims = ", ".join(
                f"{d}={n}" for d, n, h in zip(ACTION_DIMS, clipped, heavy, strict=False) if h
            )
            summary = f"clipped on more than {CLIPPED_WARN_FRACTION:.0%} of {steps} steps: {dims}"
            findings.append(Finding("numbers.clipping", name, "warning", summary, value))
        if not outliers.any() and not heavy.any():
            dims = ", ".join(f"{d}={n}" for d, n in zip(ACTION_DIMS, clipped, strict=False) if n)
            summary = f"recomputed from joints: clipped {dims or 'none'}; none beyond +-{OUTLIER:g}"
            findings.append(Finding("numbers.clipping", name, "info", summary, value))
    meta = ctx.data.metadata.get("action_clipped_count")
    recorded: list[int] = list(meta) if isinstance(meta, list) else []
    comparable = ctx.data.split == "all" and complete
    if comparable and len(recorded) == 7 and [int(v) for v in recorded[:6]] != total[:6].tolist():
        summary = (
            f"metadata action_clipped_count {recorded[:6]} differs from the "
            f"recomputed {total[:6].tolist()}"
        )
        findings.append(
            Finding(
                "numbers.clipping",
                ALL,
                "warning",
                summary,
                {"metadata": recorded, "recomputed": total},
            )
        )
    return findings + without_joints(ctx, "numbers.clipping")


@check("numbers.gripper", "action", "state")
def check_gripper(ctx: Context) -> list[Finding]:
    """``numbers.gripper``: commanded opening in [0, 1]; width within the config's range."""
    findings = []
    for name, episodes in ctx.episodes.items():
        config = ctx.configs.get(name)
        problems = []
        g = np.concatenate([ep.action[:, 6] for ep in episodes if ep.action is not None])
        w = np.concatenate([ep.state[:, 7] for ep in episodes if ep.state is not None])
        bad = np.isfinite(g) & ((g < 0) | (g > 1))
        if bad.any():
            problems.append(
                f"gripper action outside [0, 1] on {int(bad.sum())} step(s) "
                f"(range {np.nanmin(g):.3g}..{np.nanmax(g):.3g})"
            )
        if config is not None and w.size:
            lo, hi = config.gripper.width_range
            out = np.isfinite(w) & ((w < lo - WIDTH_TOL) | (w > hi + WIDTH_TOL))
            if out.any():
                problems.append(
                    f"gripper_width outside width_range [{lo:g}, {hi:g}] m on {int(out.sum())} "
                    f"step(s) (range {np.nanmin(w):.4g}..{np.nanmax(w):.4g})"
                )
        if problems:
            findings.append(Finding("numbers.gripper", name, "error", "; ".join(problems)))
        elif g.size and w.size:
            summary = (
                f"opening {np.nanmin(g):.2f}..{np.nanmax(g):.2f} in [0, 1]; width "
                f"{np.nanmin(w) * 1000:.1f}..{np.nanmax(w) * 1000:.1f} mm"
            )
            findings.append(
                Finding(
                    "numbers.gripper",
                    name,
                    "info",
                    summary,
                    [float(np.nanmin(w)), float(np.nanmax(w))],
                )
            )
    return findings


def sign_reference(metadata: object) -> np.ndarray | None:
    """``q_ref`` (xyzw) of the hemisphere rule a dataset declares; None: the 1.0.0 ``qw >= 0``."""
    if not isinstance(metadata, dict):
        return None
    q_ref = metadata.get("q_ref_xyzw")
    if not isinstance(q_ref, list) or len(q_ref) != 4:
        return None
    return np.asarray(q_ref, dtype=np.float64)


@check("numbers.quaternion", "stored_state")
def check_quaternion(ctx: Context) -> list[Finding]:
    """``numbers.quaternion``: unit norm, the declared sign rule, no sign change between steps."""
    findings = []
    q_ref = sign_reference(ctx.data.metadata)
    rule = "qw >= 0" if q_ref is None else f"q . q_ref >= 0, q_ref = {q_ref.tolist()}"
    for name, episodes in ctx.episodes.items():
        states = [ep for ep in episodes if ep.state is not None]
        if not states:
            continue
        q = np.concatenate([ep.state for ep in states])[:, 3:7].astype(np.float64)
        ok = np.all(np.isfinite(q), axis=1)
        norm_err = np.abs(np.linalg.norm(q[ok], axis=1) - 1.0)
        side = q[ok, 3] if q_ref is None else q[ok] @ q_ref
        wrong = side < QW_TOL
        problems = []
        if norm_err.size and norm_err.max() > QUAT_NORM_TOL:
            problems.append(
                f"|q| != 1 on {int((norm_err > QUAT_NORM_TOL).sum())} step(s) (max error "
                f"{norm_err.max():.2g})"
            )
        if wrong.any():
            problems.append(
                f"sign rule {rule} broken on {int(wrong.sum())}/{int(ok.sum())} step(s) (xyzw "
                "expected; stored wxyz, or an older sign rule?)"
            )
        flips = 0
        first = ""
        for ep in states:
            qs = np.asarray(ep.state)[:, 3:7].astype(np.float64)
            bad = np.flatnonzero(np.sum(qs[1:] * qs[:-1], axis=1) < 0)
            if bad.size and not first:
                first = ep.where(int(bad[0]))
            flips += int(bad.size)
        if flips:
            problems.append(
                f"the quaternion changes sign between {flips} pair(s) of consecutive steps "
                f"(q_t . q_t+1 < 0; first at {first}): the same rotation, a jump for a learner"
            )
        if problems:
            summary = "; ".join(problems)
            findings.append(
                Finding(
                    "numbers.quaternion",
                    name,
                    "error",
                    summary,
                    {"sign_rule_broken": int(wrong.sum()), "sign_changes": flips},
                )
            )
        else:
            summary = (
                f"unit (max |norm-1| {norm_err.max() if norm_err.size else 0:.1g}), {rule}, "
                "no sign change between steps"
            )
            findings.append(
                Finding(
                    "numbers.quaternion",
                    name,
                    "info",
                    summary,
                    float(norm_err.max()) if norm_err.size else 0.0,
                )
            )
    return findings


CHECKS = (check_finite, check_action_range, check_clipping, check_gripper, check_quaternion)

__all__ = [
    "CHECKS",
    "check_action_range",
    "check_clipping",
    "check_finite",
    "check_gripper",
    "check_quaternion",
    "sign_reference",
]
