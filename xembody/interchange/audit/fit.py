"""Least-squares fits the hypotheses share, and the residual they are compared by.

:func:`affine_residual` fits ``target ~ alpha * stored + beta`` per dimension (``alpha > 0``: a
unit, a fixed scale or a statistics normalization; a negative scale is a different convention)
and returns the fit with its *relative residual*: the root-mean-square error of the rows, the
largest :data:`TRIM` fraction left out (a few rows where an angle wraps or a representation is
singular), over the root-mean-square variation of the target. One refit without the rows whose
error is far above the rest keeps those rows from pulling the fit. Fewer than
:data:`MIN_FIT_ROWS` rows test nothing (the residual is NaN).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Fraction of rows with the largest errors left out of a residual.
TRIM = 0.02
#: Fewest rows a fit with free parameters tests anything on: with fewer, a scale and an offset
#: per dimension fit almost any pair of smooth signals.
MIN_FIT_ROWS = 10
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


def relative_residuals(errors: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """Trimmed RMS of row errors ``(K, N)`` over ``scales  # (K,)``, one per row of ``errors``."""
    e = np.sort(np.asarray(errors, dtype=np.float64), axis=-1)
    keep = max(1, int(np.ceil(e.shape[-1] * (1 - TRIM))))
    return np.sqrt(np.mean(e[..., :keep] ** 2, axis=-1)) / np.asarray(scales, np.float64)


def relative_residual(errors: np.ndarray, scale: float) -> float:
    """Trimmed RMS of row errors ``(N,)`` over ``scale`` (the target's RMS variation)."""
    return float(relative_residuals(np.asarray(errors)[None], np.array([scale]))[0])


def variations(targets: np.ndarray) -> np.ndarray:
    """RMS distance of each ``(N, d)`` slice of ``targets  # (K, N, d)`` from its mean."""
    centred = targets - targets.mean(axis=-2, keepdims=True)
    return np.sqrt(np.mean(np.sum(centred**2, axis=-1), axis=-1))


def variation(target: np.ndarray) -> float:
    """RMS distance of the rows ``(N, d)`` from their mean."""
    return float(variations(np.asarray(target)[None])[0])


@dataclass(frozen=True)
class Fits:
    """``alpha``, ``beta`` ``(K, d)`` and ``residual`` ``(K,)`` of :func:`affine_residuals`."""

    alpha: np.ndarray
    beta: np.ndarray
    residual: np.ndarray

    def __getitem__(self, k: int) -> Fit:
        return Fit(self.alpha[k], self.beta[k], float(self.residual[k]))


def _solve_weighted(
    stored: np.ndarray, targets: np.ndarray, weights: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per-dimension least squares of ``targets  # (K, N, d)`` on ``stored  # (N, d)`` with row
    ``weights  # (K, N)`` (0 or 1)."""
    w = weights[..., None]
    n = np.maximum(w.sum(axis=1), 1.0)  # (K, 1)
    xm = (w * stored).sum(axis=1) / n  # (K, d)
    ym = (w * targets).sum(axis=1) / n
    xc = stored - xm[:, None, :]
    yc = targets - ym[:, None, :]
    var = (w * xc * xc).sum(axis=1)
    alpha = np.where(var > 0, (w * xc * yc).sum(axis=1) / np.where(var > 0, var, 1.0), 0.0)
    return alpha, ym - alpha * xm


def affine_residuals(
    stored: np.ndarray,
    targets: np.ndarray,
    *,
    min_variation: float,
    angles: bool = False,
    scales: np.ndarray | None = None,
) -> Fits:
    """:func:`affine_residual` for ``K`` targets ``(K, N, d)`` of one ``stored  # (N, d)`` at
    once (one hypothesis per state reading, say); ``scales  # (K,)`` replace the variations."""
    X = np.asarray(stored, np.float64)
    Y = np.asarray(targets, np.float64)
    K, N, d = Y.shape
    if N < MIN_FIT_ROWS:  # too few rows to test a fit (episodes too short for the lag)
        return Fits(np.ones((K, d)), np.zeros((K, d)), np.full(K, np.nan))
    scale = variations(Y) if scales is None else np.asarray(scales, np.float64)
    untested = ~np.isfinite(scale) | (scale < min_variation)
    ones = np.ones((K, N))

    def rows(alpha: np.ndarray, beta: np.ndarray) -> np.ndarray:
        err = Y - (alpha[:, None, :] * X + beta[:, None, :])
        return np.linalg.norm(wrap_angle(err) if angles else err, axis=-1)

    alpha, beta = _solve_weighted(X, Y, ones)
    r = rows(alpha, beta)
    cut = np.maximum(5.0 * np.median(r, axis=1), np.quantile(r, 0.9, axis=1))
    keep = (r <= cut[:, None]).astype(np.float64)
    refit = keep.sum(axis=1) >= 2
    alpha2, beta2 = _solve_weighted(X, Y, np.where(refit[:, None], keep, ones))
    alpha, beta = np.where(refit[:, None], alpha2, alpha), np.where(refit[:, None], beta2, beta)
    residual = relative_residuals(rows(alpha, beta), np.where(untested, 1.0, scale))
    spread = np.sqrt(np.mean((Y - Y.mean(axis=1, keepdims=True)) ** 2, axis=1))  # (K, d)
    moving = spread > 1e-3 * spread.max(axis=1, keepdims=True)
    residual = np.where(np.any((alpha <= 0) & moving, axis=1), BAD_SIGN + residual, residual)
    residual = np.where(untested, np.nan, residual)
    alpha = np.where(untested[:, None], 1.0, alpha)
    beta = np.where(untested[:, None], 0.0, beta)
    return Fits(alpha, beta, residual)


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
    rows = MIN_FIT_ROWS if affine else 2
    if len(target) < rows or not np.isfinite(scale) or scale < min_variation:
        return Fit(np.ones(d), np.zeros(d), float("nan"))
    if not affine:
        alpha = np.ones(d) if alpha0 is None else np.asarray(alpha0, np.float64)
        err = target - alpha * stored
        err = wrap_angle(err) if angles else err
        return Fit(alpha, np.zeros(d), relative_residual(np.linalg.norm(err, axis=1), scale))
    return affine_residuals(stored, target[None], min_variation=min_variation, angles=angles,
                            scales=np.array([scale]))[0]  # fmt: skip


__all__ = [
    "BAD_SIGN",
    "MIN_FIT_ROWS",
    "TRIM",
    "Fit",
    "Fits",
    "affine_residual",
    "affine_residuals",
    "relative_residual",
    "relative_residuals",
    "variation",
    "variations",
]
