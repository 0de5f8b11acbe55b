"""Least-squares fits the hypotheses share, and the residual they are compared by.

:func:`affine_residual` fits ``target ~ alpha * stored + beta`` per dimension (``alpha > 0``: a
unit, a fixed scale or a statistics normalization; a negative scale is a different convention)
and returns the fit with its *relative residual*: the root-mean-square error of the rows, the
largest :data:`TRIM` fraction left out (a few rows where an angle wraps or a representation is
singular), over the root-mean-square variation of the target. One refit without the rows whose
error is far above the rest keeps those rows from pulling the fit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Fraction of rows with the largest errors left out of a residual.
TRIM = 0.02
#: Returned for a fit that needs a negative scale: worse than anything the decision rule accepts.
BAD_SIGN = 2.0


@dataclass(frozen=True)
class Fit:
    """``alpha``, ``beta`` ``(d,)`` (``target ~ alpha * stored + beta``) and the relative
    ``residual`` (NaN: the target does not move)."""

    alpha: np.ndarray
    beta: np.ndarray
    residual: float


def wrap_angle(x: np.ndarray) -> np.ndarray:
    """Angles (radians) wrapped into ``[-pi, pi)``."""
    return (x + np.pi) % (2 * np.pi) - np.pi


def relative_residual(errors: np.ndarray, scale: float) -> float:
    """Trimmed RMS of row errors ``(N,)`` over ``scale`` (the target's RMS variation)."""
    e = np.sort(np.asarray(errors, dtype=np.float64))
    keep = max(1, int(np.ceil(len(e) * (1 - TRIM))))
    return float(np.sqrt(np.mean(e[:keep] ** 2)) / scale)


def variation(target: np.ndarray) -> float:
    """RMS distance of the rows ``(N, d)`` from their mean."""
    return float(np.sqrt(np.mean(np.sum((target - target.mean(axis=0)) ** 2, axis=-1))))


def _solve(stored: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    xm, ym = stored.mean(axis=0), target.mean(axis=0)
    xc, yc = stored - xm, target - ym
    var = np.sum(xc * xc, axis=0)
    alpha = np.where(var > 0, np.sum(xc * yc, axis=0) / np.where(var > 0, var, 1.0), 0.0)
    return alpha, ym - alpha * xm


def affine_residual(
    stored: np.ndarray,
    target: np.ndarray,
    *,
    min_variation: float,
    angles: bool = False,
    affine: bool = True,
    alpha0: np.ndarray | None = None,
    scale: float | None = None,
) -> Fit:
    """Fit ``target  # (N, d)`` by ``alpha * stored + beta`` per dimension (module docstring).

    ``angles``: errors are wrapped into ``[-pi, pi)``. ``affine=False``: no fit, the fixed scale
    ``alpha0`` (default 1) and no offset. Returns NaN as residual when the target's variation is
    below ``min_variation`` (the data does not test the hypothesis). ``scale``: the residual's
    denominator instead of the target's variation.
    """
    scale = variation(target) if scale is None else float(scale)
    d = target.shape[1]
    if len(target) < 2 or not np.isfinite(scale) or scale < min_variation:
        return Fit(np.ones(d), np.zeros(d), float("nan"))
    if not affine:
        alpha = np.ones(d) if alpha0 is None else np.asarray(alpha0, np.float64)
        err = target - alpha * stored
        err = wrap_angle(err) if angles else err
        return Fit(alpha, np.zeros(d), relative_residual(np.linalg.norm(err, axis=1), scale))
    alpha, beta = _solve(stored, target)
    err = target - (alpha * stored + beta)
    err = wrap_angle(err) if angles else err
    rows = np.linalg.norm(err, axis=1)
    cut = max(5.0 * float(np.median(rows)), float(np.quantile(rows, 0.9)))
    keep = rows <= cut
    if 2 <= keep.sum() < len(rows):
        alpha, beta = _solve(stored[keep], target[keep])
        err = target - (alpha * stored + beta)
        err = wrap_angle(err) if angles else err
        rows = np.linalg.norm(err, axis=1)
    residual = relative_residual(rows, scale)
    spread = np.sqrt(np.mean((target - target.mean(axis=0)) ** 2, axis=0))
    moving = spread > 1e-3 * float(np.max(spread))
    if np.any((alpha <= 0) & moving):
        residual = BAD_SIGN + residual
    return Fit(alpha, beta, residual)


__all__ = ["BAD_SIGN", "TRIM", "Fit", "affine_residual", "relative_residual", "variation"]
