"""The dataset's end-effector pose against forward kinematics: base and TCP frames, units.

With joints and a registered robot, a state pose ``D[t]`` (the data's frame, its units) and the
robot's canonical TCP pose ``F[t]`` (URDF forward kinematics, metres) are related by
``D[t] = X @ F[t] @ Y``: ``X`` the canonical base frame in the data's frame, ``Y`` the data's
end-effector frame in the canonical TCP frame, and the data's positions divided by its length
unit. :func:`fit_frames` solves it by least squares:

1. ``R_Y``: relative rotations ``R_D[0]^T R_D[t] = R_Y^T (R_F[0]^T R_F[t]) R_Y``, so their
   rotation vectors are aligned by one rotation (scipy's ``align_vectors``, Kabsch);
2. ``R_X``: the mean rotation (scipy) of ``R_D[t] R_Y^T R_F[t]^T``;
3. positions: ``p_D = R_X R_F y' + c R_X p_F + x'`` is linear in ``(y', c, x')`` with
   ``c = 1 / unit``.

The residuals are the distances between ``D[t]`` and ``X F[t] Y`` in millimetres and degrees.
The fit needs the orientation to turn about two different axes; with a single axis of motion the
rotation about it is left to the data (:attr:`FrameFit.excited` is False); with fewer than
:data:`~xembody.interchange.audit.fit.MIN_FIT_ROWS` poses it tests nothing.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from xembody.interchange.audit.fit import MIN_FIT_ROWS
from xembody.interchange.audit.motion import rotation_distance
from xembody.normalize.rotations import matrix_to_rotvec


@dataclass(frozen=True)
class FrameFit:
    """``X``, ``Y`` ``(4, 4)`` (metres), ``unit`` (data length unit in metres), the residuals
    (``position_mm``, ``rotation_deg``: RMS; ``rotation_relative``: RMS angle error over the RMS
    relative rotation), and whether the rotation motion spans two axes (``excited``)."""

    X: np.ndarray
    Y: np.ndarray
    unit: float
    position_mm: float
    rotation_deg: float
    rotation_relative: float
    excited: bool
    #: RMS position error over the RMS variation of the positions
    position_relative: float = float("nan")
    #: how closely the data locate the frames' offsets: three standard errors of the fitted
    #: translations of ``X`` and ``Y`` (the larger, mm; with little turning the two trade off)
    offset_mm: float = float("nan")

    @property
    def relative(self) -> float:
        """The larger of the two relative residuals (what the state's representation is tested
        by: a wrong one can keep the rotations consistent by turning the frames, not the
        positions)."""
        parts = [r for r in (self.rotation_relative, self.position_relative) if np.isfinite(r)]
        return max(parts) if parts else float("nan")


def _relative_rotvecs(R: np.ndarray, starts: np.ndarray) -> np.ndarray:
    return matrix_to_rotvec(np.swapaxes(R[starts], -1, -2) @ R)


def fit_frames(
    R_data: np.ndarray,
    p_data: np.ndarray,
    F: np.ndarray,
    episode_start: np.ndarray,
) -> FrameFit:
    """Fit ``D = X F Y`` (module docstring) over poses ``R_data  # (P, 3, 3)``,
    ``p_data  # (P, 3)`` and ``F  # (P, 4, 4)``; ``episode_start  # (P,)`` is the index of the
    first pose of each pose's episode (relative rotations stay inside an episode)."""
    R_F = F[:, :3, :3]
    a = _relative_rotvecs(R_data, episode_start)
    b = _relative_rotvecs(R_F, episode_start)
    moving = np.linalg.norm(b, axis=1) > 1e-4
    excited = False
    R_Y = np.eye(3)
    if moving.sum() >= 2:
        sv = np.linalg.svd(b[moving], compute_uv=False)
        excited = bool(sv[1] > 1e-2 * sv[0])
        with warnings.catch_warnings():  # one axis of motion: reported as not excited
            warnings.simplefilter("ignore", UserWarning)
            rot, _ = Rotation.align_vectors(a[moving], b[moving])
        R_Y = rot.as_matrix().T
    R_X = Rotation.from_matrix(R_data @ R_Y.T @ np.swapaxes(R_F, -1, -2)).mean().as_matrix()
    n = len(p_data)
    A = np.zeros((3 * n, 7))
    A[:, :3] = (R_X @ R_F).reshape(3 * n, 3)
    A[:, 3] = (F[:, :3, 3] @ R_X.T).reshape(3 * n)
    A[:, 4:] = np.tile(np.eye(3), (n, 1))
    sol, *_ = np.linalg.lstsq(A, p_data.reshape(3 * n), rcond=None)
    c = float(sol[3]) if abs(sol[3]) > 1e-12 else 1.0
    unit = 1.0 / c
    offset_mm = _offset_uncertainty(A, sol, p_data.reshape(3 * n)) * abs(unit) * 1e3
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R_X, sol[4:] * unit
    Y = np.eye(4)
    Y[:3, :3], Y[:3, 3] = R_Y, sol[:3] * unit
    pred = X @ F @ Y
    pos_err = np.linalg.norm(pred[:, :3, 3] - p_data * unit, axis=1)
    rot_err = rotation_distance(pred[:, :3, :3], R_data)
    motion = float(np.sqrt(np.mean(np.sum(b * b, axis=1))))
    relative = float(np.sqrt(np.mean(rot_err**2)) / motion) if motion > 1e-5 else float("nan")
    p_m = p_data * unit
    spread = float(np.sqrt(np.mean(np.sum((p_m - p_m.mean(axis=0)) ** 2, axis=1))))
    pos_rms = float(np.sqrt(np.mean(pos_err**2)))
    position_relative = pos_rms / spread if spread > 1e-9 else float("nan")
    if n < MIN_FIT_ROWS:  # seven position unknowns and two rotations fit almost any few poses
        relative = position_relative = float("nan")
        excited = False
    return FrameFit(
        X, Y, unit, pos_rms * 1e3, float(np.degrees(np.sqrt(np.mean(rot_err**2)))), relative,
        excited, position_relative, offset_mm,
    )  # fmt: skip


def _offset_uncertainty(A: np.ndarray, sol: np.ndarray, b: np.ndarray) -> float:
    """Three standard errors of the least-squares translations ``sol[:3]`` and ``sol[4:]`` of
    ``A sol = b`` (data units; NaN: too few rows), from the residual variance."""
    dof = A.shape[0] - A.shape[1]
    if dof <= 0:
        return float("nan")
    variance = float(np.sum((A @ sol - b) ** 2)) / dof
    cov = variance * np.linalg.pinv(A.T @ A)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return 3.0 * float(max(se[:3].max(), se[4:].max()))


__all__ = ["FrameFit", "fit_frames"]
