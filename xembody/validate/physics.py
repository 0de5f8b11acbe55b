"""Physics checks: joint limits, workspace, FK consistency, actions vs states.

Check ids: ``physics.joint_limits`` (``joint_state`` inside the registry's URDF limits),
``physics.workspace`` (TCP inside ``config.workspace``), ``physics.fk`` (stored ``state`` equals
the URDF FK of stored ``joint_state``: 1e-5 m, 1e-4 rad), ``physics.actions`` (the stored action
equals the one recomputed from the joints wherever that is not clipped, the last step's motion to
``episode_metadata/final_joint_state``: no step holds a motion that was not executed; a build
without it, older than xdemo 3.0.0, ends on a zero-motion placeholder: a warning),
and ``physics.integration`` (integrating the unscaled stored actions from each stored state
reproduces the next stored state, where not clipped). ``physics.gripper`` and
``physics.timestamps`` (signals over time) are in :mod:`xembody.validate.gripper_timing`.
"""

from __future__ import annotations

import numpy as np

from xembody.normalize.rotations import (
    angle_between,
    matrix_to_quat_xyzw,
    quat_angle_between,
    quat_xyzw_to_matrix,
)
from xembody.validate.context import (
    ACTION_BOUNDS,
    ACTION_DIMS,
    Context,
    arm_joints,
    without_joints,
)
from xembody.validate.episodes import EpisodeData
from xembody.validate.report import Finding, Severity, check

#: Beyond a limit by more than this (rad or m) is an error (the builder's quarantine tolerance).
JOINT_LIMIT_TOL = 0.01
POS_TOL = 1e-5  # m
ROT_TOL = 1e-4  # rad
#: Scaled-action tolerance per dimension (1e-5 m / 0.05, 1e-4 rad / 0.5).
ACTION_TOL = np.array([POS_TOL / 0.05] * 3 + [ROT_TOL / 0.5] * 3)
#: More than this fraction of steps outside the workspace is an error (a frame problem).
WORKSPACE_ERROR_FRACTION = 0.5


def _state_poses(state: np.ndarray) -> np.ndarray:
    """``T  # (T, 4, 4)`` from stored states (quaternion normalized)."""

    q = state[:, 3:7].astype(np.float64)
    q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), 1e-12)
    T = np.tile(np.eye(4), (state.shape[0], 1, 1))
    T[:, :3, :3] = quat_xyzw_to_matrix(q)
    T[:, :3, 3] = state[:, :3]
    return T


def _ratio(stored: np.ndarray, reference: np.ndarray) -> float:
    """Least-squares ``k`` in ``stored = k * reference`` (NaN if the reference is ~0)."""
    den = float(np.sum(reference * reference))
    return float(np.sum(stored * reference) / den) if den > 1e-12 else float("nan")


def _diagnose_dims(stored: np.ndarray, reference: np.ndarray, bad: np.ndarray) -> str:
    """``dy: stored = -1.00 x expected`` for the dimensions in ``bad``."""
    parts = []
    for d in np.flatnonzero(bad):
        k = _ratio(stored[:, d], reference[:, d])
        if np.isfinite(k) and abs(k + 1) < 0.05:
            parts.append(f"{ACTION_DIMS[d]} sign flipped (stored = {k:+.2f} x expected)")
        elif np.isfinite(k) and abs(k - 1) > 0.05:
            parts.append(f"{ACTION_DIMS[d]} scaled (stored = {k:+.2f} x expected)")
        else:
            parts.append(f"{ACTION_DIMS[d]} differs")
    return "; ".join(parts)


@check("physics.joint_limits", "joint_state")
def check_joint_limits(ctx: Context) -> list[Finding]:
    """``physics.joint_limits``: each joint inside [lower, upper] (+-0.01 tolerated, warned)."""
    findings = []
    for name, episodes, config in ctx.registered():
        limits = np.asarray(config.joint_limits)  # (dof, 2)
        worst = np.zeros(config.dof)
        first: dict[int, str] = {}
        checked = 0
        for ep in episodes:
            q = arm_joints(ep, config.dof)
            if q is None:
                continue
            checked += 1
            over = np.maximum(limits[:, 0] - q, q - limits[:, 1])  # (T, dof), > 0 outside
            over = np.where(np.isfinite(over), over, 0.0)
            worst = np.maximum(worst, over.max(axis=0))
            for j in np.flatnonzero(over.max(axis=0) > JOINT_LIMIT_TOL):
                if j not in first:
                    t = int(np.argmax(over[:, j]))
                    first[j] = (
                        f"{config.joint_names[j]} = {q[t, j]:+.4f} outside "
                        f"[{limits[j, 0]:+.4f}, {limits[j, 1]:+.4f}] at {ep.where(t)}"
                    )
        if not checked:
            continue  # no joint state: without_joints says so
        errors = [first[j] for j in sorted(first)]
        slight = [
            config.joint_names[j] for j in np.flatnonzero((worst > 0) & (worst <= JOINT_LIMIT_TOL))
        ]
        if errors:
            summary = f"{len(errors)} joint(s) beyond the URDF limits: " + "; ".join(errors)
            findings.append(
                Finding(
                    "physics.joint_limits",
                    name,
                    "error",
                    summary,
                    {config.joint_names[j]: worst[j] for j in sorted(first)},
                )
            )
        if slight:
            summary = f"within {JOINT_LIMIT_TOL} of the limits but outside: {', '.join(slight)}"
            findings.append(Finding("physics.joint_limits", name, "warning", summary, worst))
        if not errors and not slight:
            margin = -worst.max() if worst.size else 0.0
            summary = f"all {config.dof} joints inside the URDF limits (closest {margin:.3f})"
            findings.append(Finding("physics.joint_limits", name, "info", summary, margin))
    return findings + without_joints(ctx, "physics.joint_limits")


@check("physics.workspace", "state")
def check_workspace(ctx: Context) -> list[Finding]:
    """``physics.workspace``: TCP positions inside ``config.workspace`` (canonical frame)."""
    findings = []
    for name, episodes, config in ctx.registered():
        states = [ep.state for ep in episodes if ep.state is not None]
        if not states:
            continue
        p = np.concatenate(states)[:, :3].astype(np.float64)
        p = p[np.all(np.isfinite(p), axis=1)]
        if not p.size:
            continue
        ws = np.asarray(config.workspace)  # (3, 2)
        outside = np.any((p < ws[:, 0]) | (p > ws[:, 1]), axis=1)
        frac = float(outside.mean())
        box = ", ".join(
            f"{ax} {lo:+.2f}..{hi:+.2f}"
            for ax, lo, hi in zip("xyz", p.min(0), p.max(0), strict=True)
        )
        declared = ", ".join(
            f"{ax} {lo:+.2f}..{hi:+.2f}" for ax, (lo, hi) in zip("xyz", ws, strict=True)
        )
        if frac == 0:
            summary = f"TCP inside the workspace ({box} m within {declared})"
            findings.append(Finding("physics.workspace", name, "info", summary, 0.0))
        else:
            severity: Severity = "error" if frac > WORKSPACE_ERROR_FRACTION else "warning"
            summary = (
                f"TCP outside the declared workspace on {frac:.0%} of {len(p)} steps "
                f"(TCP {box} m; declared {declared})"
            )
            findings.append(Finding("physics.workspace", name, severity, summary, frac))
    return findings


def _fk_diagnosis(stored: np.ndarray, T_fk: np.ndarray) -> str:

    hints = []
    q_fk = matrix_to_quat_xyzw(T_fk[:, :3, :3])
    q_st = stored[:, 3:7].astype(np.float64)
    if np.median(quat_angle_between(q_st[:, [1, 2, 3, 0]], q_fk)) < 1e-3:
        hints.append("stored quaternion is wxyz, expected xyzw")
    offset = np.median(stored[:, :3] - T_fk[:, :3, 3], axis=0)
    spread = np.abs(stored[:, :3] - T_fk[:, :3, 3] - offset).max()
    if np.linalg.norm(offset) > 10 * POS_TOL and spread < 0.1 * np.linalg.norm(offset):
        hints.append(
            "positions offset by a constant (" + ", ".join(f"{v:+.3f}" for v in offset) + ") m"
        )
    return ("; " + "; ".join(hints)) if hints else ""


@check("physics.fk", "stored_state", "joint_state")
def check_fk(ctx: Context) -> list[Finding]:
    """``physics.fk``: stored ``state`` = URDF FK of stored ``joint_state``."""

    findings = []
    for name, episodes in ctx.episodes.items():
        if name not in ctx.configs:
            continue
        pos_err = rot_err = 0.0
        bad: list[tuple[EpisodeData, int, float, float]] = []
        checked = 0
        for ep in episodes:
            T_fk = ctx.fk.get(ep.episode_id)
            if T_fk is None or ep.state is None or ep.state.shape[0] != T_fk.shape[0]:
                continue
            checked += 1
            s = ep.state.astype(np.float64)
            dp = np.linalg.norm(s[:, :3] - T_fk[:, :3, 3], axis=1)
            dr = quat_angle_between(s[:, 3:7], matrix_to_quat_xyzw(T_fk[:, :3, :3]))
            dp, dr = np.nan_to_num(dp, nan=np.inf), np.nan_to_num(dr, nan=np.inf)
            pos_err, rot_err = max(pos_err, float(dp.max())), max(rot_err, float(dr.max()))
            wrong = (dp > POS_TOL) | (dr > ROT_TOL)
            if wrong.any():
                t = int(np.flatnonzero(wrong)[0])
                bad.append((ep, t, float(dp.max()), float(dr.max())))
        if not checked:
            continue
        value = {"max_pos_err_m": pos_err, "max_rot_err_rad": rot_err}
        summary = (
            f"state = FK(joint_state) within {pos_err * 1000:.2g} mm, {rot_err:.2g} rad "
            f"({checked} episodes)"
        )
        if bad:
            ep, t, _, _ = bad[0]
            hint = _fk_diagnosis(np.asarray(ep.state), ctx.fk[ep.episode_id])
            summary = (
                f"state != FK(joint_state) in {len(bad)}/{checked} episode(s): max "
                f"{pos_err * 1000:.3g} mm, {rot_err:.3g} rad (first at {ep.where(t)})" + hint
            )
        findings.append(Finding("physics.fk", name, "error" if bad else "info", summary, value))
    return findings + without_joints(ctx, "physics.fk")


@check("physics.actions", "stored_action", "joint_state")
def check_actions(ctx: Context) -> list[Finding]:
    """``physics.actions``: stored action = recomputed from joints (unclipped steps), the last
    step's motion to the final pose (a build without one: zero motion, a warning)."""
    findings = []
    for name, episodes in ctx.episodes.items():
        stored_all, ref_all, bad_eps, last_bad, placeholders = [], [], [], [], []
        for ep in episodes:
            raw = ctx.recomputed.get(ep.episode_id)
            if raw is None or ep.action is None:
                continue
            ref = raw / ACTION_BOUNDS
            final = ep.episode_id in ctx.final_fk
            n = ep.num_steps if final else ep.num_steps - 1  # rows with a recomputed motion
            keep = np.all(np.abs(ref[:n, :6]) <= 1.0, axis=1) & np.all(
                np.isfinite(ep.action[:n, :6]), axis=1
            )
            stored, expected = ep.action[:n, :6][keep].astype(np.float64), ref[:n, :6][keep]
            stored_all.append(stored)
            ref_all.append(expected)
            if stored.size and np.any(np.abs(stored - expected) > ACTION_TOL):
                bad_eps.append(ep)
            if not final and np.any(ep.action[-1, :6] != 0):
                last_bad.append(ep)
            elif not final:
                placeholders.append(ep)
        if not stored_all:
            continue
        stored, expected = np.concatenate(stored_all), np.concatenate(ref_all)
        err = np.abs(stored - expected).max(0) if stored.size else np.zeros(6)
        value = {"max_err_scaled": err, "steps": int(stored.shape[0])}
        if bad_eps:
            dims = err > ACTION_TOL
            summary = (
                f"stored action != action recomputed from joint_state (FK) in "
                f"{len(bad_eps)}/{len(episodes)} episode(s): "
                + _diagnose_dims(stored, expected, dims)
            )
            findings.append(Finding("physics.actions", name, "error", summary, value))
        if last_bad:
            summary = (
                f"{len(last_bad)} episode(s) end with a motion but have no "
                "episode_metadata/final_joint_state to check it against, e.g. "
                f"{last_bad[0].episode_id}"
            )
            findings.append(Finding("physics.actions", name, "error", summary, len(last_bad)))
        if placeholders:
            summary = (
                f"{len(placeholders)} episode(s) end on a zero-motion placeholder that was never "
                "executed (a build older than xdemo 3.0.0: no episode_metadata/final_state); "
                "Octo, OpenVLA and LeRobot train on it as a target: rebuild, e.g. "
                f"{placeholders[0].episode_id}"
            )
            findings.append(Finding("physics.actions", name, "warning", summary, len(placeholders)))
        if not bad_eps and not last_bad:
            summary = (
                f"stored = recomputed from joints on {stored.shape[0]} unclipped steps "
                f"(max error {err.max():.1g} scaled)"
                + ("" if placeholders else ", the last step's to the final pose")
            )
            findings.append(Finding("physics.actions", name, "info", summary, value))
    return findings + without_joints(ctx, "physics.actions")


@check("physics.integration", "stored_state", "stored_action")
def check_integration(ctx: Context) -> list[Finding]:
    """``physics.integration``: ``integrate(state[t], unscale(action[t])) = state[t+1]``."""
    from xembody.normalize.actions import integrate_actions

    findings = []
    for name, episodes in ctx.episodes.items():
        pos_err = rot_err = 0.0
        bad = []
        stored_d, state_d = [], []
        checked = 0
        for ep in episodes:
            if ep.state is None or ep.action is None or ep.num_steps < 2:
                continue
            a = ep.action[:-1].astype(np.float64)
            keep = np.all(np.abs(a[:, :6]) < 1.0 - 1e-6, axis=1) & np.all(np.isfinite(a), axis=1)
            keep &= np.all(np.isfinite(ep.state[:-1]), axis=1) & np.all(
                np.isfinite(ep.state[1:]), axis=1
            )
            if not keep.any():
                continue
            checked += 1
            T = _state_poses(ep.state.astype(np.float64))
            raw = a[keep] * ACTION_BOUNDS
            pred = integrate_actions(T[:-1][keep], raw[:, None, :])[:, 1]  # (K, 4, 4)
            target = T[1:][keep]
            dp = np.linalg.norm(pred[:, :3, 3] - target[:, :3, 3], axis=1)
            dr = angle_between(pred[:, :3, :3], target[:, :3, :3])
            pos_err, rot_err = max(pos_err, float(dp.max())), max(rot_err, float(dr.max()))
            stored_d.append(raw[:, :3])
            state_d.append(target[:, :3, 3] - T[:-1][keep][:, :3, 3])
            if dp.max() > POS_TOL or dr.max() > ROT_TOL:
                bad.append(ep)
        if not checked:
            continue
        value = {"max_pos_err_m": pos_err, "max_rot_err_rad": rot_err}
        summary = (
            f"integrated actions reproduce the states within {pos_err * 1000:.2g} mm, "
            f"{rot_err:.2g} rad (unclipped steps)"
        )
        if bad:
            s, d = np.concatenate(stored_d), np.concatenate(state_d)
            dims = np.zeros(7, dtype=bool)
            dims[:3] = np.abs(s - d).max(0) > POS_TOL
            hint = _diagnose_dims(s, d, dims[:3]) if dims.any() else "rotation differs"
            summary = (
                f"integrated actions miss the next state in {len(bad)}/{checked} "
                f"episode(s): max {pos_err * 1000:.3g} mm, {rot_err:.3g} rad; {hint}"
            )
        severity: Severity = "error" if bad else "info"
        findings.append(Finding("physics.integration", name, severity, summary, value))
    return findings


CHECKS = (
    check_joint_limits,
    check_workspace,
    check_fk,
    check_actions,
    check_integration,
)

__all__ = [
    "CHECKS",
    "check_actions",
    "check_fk",
    "check_integration",
    "check_joint_limits",
    "check_workspace",
]
