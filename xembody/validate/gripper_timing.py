"""Signals over time: ``physics.gripper`` and ``physics.timestamps``.

``physics.gripper``: the commanded opening moves with the measured finger width (1 = open), by
the correlation of their changes at a few lags. ``physics.timestamps``: increasing, the period
within 20 % of the control rate.
"""

from __future__ import annotations

import numpy as np

from xembody.validate.context import Context
from xembody.validate.report import Finding, Severity, check

PERIOD_TOL = 0.2
GRIPPER_LAGS = (0, 1, 2, 3, 5)
GRIPPER_INVERTED_CORR = -0.3


def _lagged_corr(g: np.ndarray, o: np.ndarray, lag: int) -> float:
    a, b = (g[:-lag], o[lag:]) if lag else (g, o)
    if a.size < 3 or np.std(a) < 1e-9 or np.std(b) < 1e-9:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


@check("physics.gripper", "action", "state")
def check_gripper(ctx: Context) -> list[Finding]:
    """``physics.gripper``: commanded opening correlates positively with the finger width."""
    from xembody.normalize.gripper import width_to_opening

    findings = []
    for name, episodes, config in ctx.registered():
        if config.gripper.type == "none":
            continue
        corrs = {lag: [] for lag in GRIPPER_LAGS}  # type: dict[int, list[float]]
        for ep in episodes:
            if ep.action is None or ep.state is None:
                continue
            g = ep.action[:, 6].astype(np.float64)
            o = width_to_opening(config.gripper, ep.state[:, 7].astype(np.float64))
            if not (np.all(np.isfinite(g)) and np.all(np.isfinite(o))):
                continue
            for lag in GRIPPER_LAGS:
                c = _lagged_corr(g, o, lag)
                if np.isfinite(c):
                    corrs[lag].append(c)
        medians = {lag: float(np.median(v)) for lag, v in corrs.items() if v}
        if not medians:
            findings.append(
                Finding(
                    "physics.gripper",
                    name,
                    "info",
                    "gripper command or width never changes within an episode: not checked",
                )
            )
            continue
        best_lag = max(medians, key=lambda k: medians[k])
        best = medians[best_lag]
        severity: Severity
        if best < GRIPPER_INVERTED_CORR:
            severity, summary = (
                "error",
                (
                    f"commanded opening anti-correlates with the finger width (corr "
                    f"{best:+.2f}): gripper inverted? (1 must be open)"
                ),
            )
        elif best < -GRIPPER_INVERTED_CORR:
            severity, summary = (
                "warning",
                (
                    f"commanded opening barely follows the finger width (best corr {best:+.2f} "
                    f"at lag {best_lag})"
                ),
            )
        else:
            severity, summary = (
                "info",
                (
                    f"commanded opening follows the finger width (corr {best:+.2f} at lag "
                    f"{best_lag} steps): 1 = open"
                ),
            )
        findings.append(Finding("physics.gripper", name, severity, summary, medians))
    return findings


@check("physics.timestamps", "timestamp")
def check_timestamps(ctx: Context) -> list[Finding]:
    """``physics.timestamps``: strictly increasing; period within 20 % of ``1 / control_hz``."""
    findings = []
    for name, episodes, config in ctx.registered():
        period = 1.0 / config.control_hz
        errors, warnings = [], []
        medians = []
        for ep in episodes:
            ts = ep.timestamp
            if ts is None or ts.size < 2 or not np.all(np.isfinite(ts)):
                continue
            dt = np.diff(ts)
            if np.any(dt <= 0):
                t = int(np.flatnonzero(dt <= 0)[0]) + 1
                errors.append(f"not increasing at {ep.where(t)} ({ts[t - 1]:.4f} -> {ts[t]:.4f})")
                continue
            med = float(np.median(dt))
            medians.append(med)
            if abs(med - period) > PERIOD_TOL * period:
                errors.append(
                    f"{ep.episode_id}: period {med * 1000:.1f} ms, expected "
                    f"{period * 1000:.1f} ms ({config.control_hz:g} Hz)"
                )
            off = np.abs(dt - period) > PERIOD_TOL * period
            if off.any() and abs(med - period) <= PERIOD_TOL * period:
                warnings.append(f"{ep.episode_id}: {int(off.sum())} step(s) off the period")
            if abs(ts[0]) > 0.5 * period:
                warnings.append(f"{ep.episode_id}: starts at {ts[0]:.3f} s, expected 0")
        if errors:
            summary = f"{len(errors)} episode(s): " + "; ".join(errors[:2])
            findings.append(Finding("physics.timestamps", name, "error", summary, len(errors)))
        if warnings:
            summary = f"{len(warnings)} episode(s): " + "; ".join(warnings[:2])
            findings.append(Finding("physics.timestamps", name, "warning", summary, len(warnings)))
        if not errors and not warnings and medians:
            summary = (
                f"increasing, period {np.median(medians) * 1000:.1f} ms ({config.control_hz:g} Hz)"
            )
            findings.append(
                Finding("physics.timestamps", name, "info", summary, float(np.median(medians)))
            )
    return findings


CHECKS = (check_gripper, check_timestamps)

__all__ = ["CHECKS", "GRIPPER_LAGS", "PERIOD_TOL", "check_gripper", "check_timestamps"]
