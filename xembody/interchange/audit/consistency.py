"""The winning hypothesis re-scored on every episode: do all episodes follow one convention?

The search decides on a sample of episodes. Here the winner's fit (its scales and offsets as
fitted, no refit) predicts every episode's motion, and each episode gets its own residual: the
translation and, when the action's rotation was decided, the rotation (end-effector kinds), or
the joints (joint kinds). An episode whose residual is far above the others
(:data:`OUTLIER_FACTOR` times the median, and above :data:`OUTLIER_FLOOR`) follows some other
convention, and the report names it: a dataset pooled from differently written sources.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from xembody.interchange.audit.data import AuditEpisode
from xembody.interchange.audit.findings import Finding, fmt, stated, undetermined
from xembody.interchange.audit.fit import relative_residual, variation, wrap_angle
from xembody.interchange.audit.motion import Hypothesis, rotation_distance
from xembody.normalize.rotations import (
    ANGLE_UNITS,
    ROTATION_SIZES,
    decode_rotation,
    encode_rotation,
)

OUTLIER_FACTOR = 10.0
OUTLIER_FLOOR = 0.05


def episode_residuals(
    episodes: Sequence[AuditEpisode],
    best: Hypothesis,
    state_rotation: str | None,
    state_unit: str,
    fk: Sequence[np.ndarray] | None = None,
    rotation_index: int | None = None,
) -> np.ndarray:
    """The residual of ``best`` on each episode (NaN: the episode does not test it).

    ``fk``: per episode, the canonical TCP poses ``(T, 4, 4)`` (used when there is no state);
    the state's position starts at ``best.position_index``, its rotation at ``rotation_index``.
    """
    out = np.full(len(episodes), np.nan)
    for i, e in enumerate(episodes):
        T = e.num_steps
        t = np.arange(T)
        if best.kind in ("joint_motion", "joint_absolute"):
            if e.joints is None or best.joints_fit is None:
                continue
            q = e.joints[:, : best.joints_fit.alpha.shape[0]]
            rows, target = _targets(best.kind == "joint_absolute", best.lag, T, q)
            X = e.action[rows, best.joints_index or 0 :][:, : q.shape[1]]
            pred = best.joints_fit.alpha * X + best.joints_fit.beta
            out[i] = _residual(target, pred)
            continue
        if best.translation_fit is None:
            continue
        if e.state is not None:
            at = best.position_index or 0
            p = e.state[:, at : at + 3]
            R = None
            if state_rotation is not None and rotation_index is not None:
                size = ROTATION_SIZES[state_rotation]
                values = e.state[:, rotation_index : rotation_index + size]
                R = decode_rotation(values, state_rotation, state_unit)
        elif fk is not None:
            p, R = fk[i][:, :3, 3], fk[i][:, :3, :3]
        else:
            continue
        absolute = best.kind == "ee_absolute"
        rows, target = _targets(absolute, best.lag, T, p)
        if best.frame == "tool" and R is not None and not absolute:
            m = t[rows] + best.lag - 1
            target = np.einsum("tji,tj->ti", R[m], target)
        j = best.translation_index or 0
        fit = best.translation_fit
        parts = [_residual(target, fit.alpha * e.action[rows, j : j + 3] + fit.beta)]
        if R is not None and best.rotation is not None and best.rotation_index is not None:
            parts.append(_rotation_residual(e, best, R, absolute))
        parts = [r for r in parts if np.isfinite(r)]
        out[i] = max(parts) if parts else np.nan
    return out


def _targets(absolute: bool, lag: int, T: int, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(T)
    if absolute:
        rows = t[t + lag <= T - 1]
        return rows, values[rows + lag]
    m = t + lag - 1
    rows = t[(m >= 0) & (m <= T - 2)]
    m = rows + lag - 1
    return rows, values[m + 1] - values[m]


def _residual(target: np.ndarray, pred: np.ndarray, angles: bool = False) -> float:
    scale = variation(target)
    if len(target) < 2 or scale <= 1e-12:
        return float("nan")
    err = target - pred
    err = wrap_angle(err) if angles else err
    return relative_residual(np.linalg.norm(err, axis=1), scale)


def _rotation_residual(e: AuditEpisode, h: Hypothesis, R: np.ndarray, absolute: bool) -> float:
    assert h.rotation is not None and h.rotation_index is not None
    T = e.num_steps
    t = np.arange(T)
    if absolute:
        rows = t[t + h.lag <= T - 1]
        target = R[rows + h.lag]
        scale = 1.0
    else:
        m = t + h.lag - 1
        rows = t[(m >= 0) & (m <= T - 2)]
        a, b = rows + h.lag - 1, rows + h.lag
        if h.frame == "tool":
            target = np.swapaxes(R[a], -1, -2) @ R[b]
        else:
            target = R[b] @ np.swapaxes(R[a], -1, -2)
        scale = float(np.sqrt(np.mean(rotation_distance(target, np.broadcast_to(
            np.eye(3), target.shape)) ** 2)))  # fmt: skip
    if len(rows) < 2 or scale < 1e-5:
        return float("nan")
    values = e.action[rows, h.rotation_index : h.rotation_index + ROTATION_SIZES[h.rotation]]
    if h.rotation_unit in ANGLE_UNITS or h.rotation_fit is None:
        decoded = decode_rotation(values, h.rotation, h.rotation_unit or "rad")
        return relative_residual(rotation_distance(decoded, target), scale)
    encoded = encode_rotation(target, h.rotation, "rad")
    pred = h.rotation_fit.alpha * values + h.rotation_fit.beta
    return relative_residual(np.linalg.norm(wrap_angle(encoded - pred), axis=1), scale)


def consistency(episodes: Sequence[AuditEpisode], residuals: np.ndarray) -> Finding:
    """The ``consistency`` finding: every episode follows the winner, or which do not."""
    tested = np.flatnonzero(np.isfinite(residuals))
    if tested.size == 0:
        return undetermined("consistency", "no episode tests the winning hypothesis")
    r = residuals[tested]
    median = float(np.median(r))
    limit = max(OUTLIER_FACTOR * median, OUTLIER_FLOOR)
    bad = tested[r > limit]
    worst = int(tested[np.argmax(r)])
    if bad.size == 0:
        return stated(
            "consistency", "all episodes", f"all {tested.size} tested episodes",
            f"median episode residual {fmt(median)}, worst {fmt(float(r.max()))} "
            f"({episodes[worst].where})",
        )  # fmt: skip
    names = ", ".join(episodes[i].where for i in bad[:3]) + (" ..." if bad.size > 3 else "")
    return stated(
        "consistency", [episodes[i].where for i in bad],
        f"{bad.size} of {tested.size} episodes differ",
        f"residual above {fmt(limit)} (median {fmt(median)}): {names}", "medium",
    )  # fmt: skip


__all__ = ["OUTLIER_FACTOR", "OUTLIER_FLOOR", "consistency", "episode_residuals"]
