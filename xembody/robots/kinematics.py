"""URDF forward kinematics, TCP Jacobian and batched inverse kinematics (pytorch-kinematics).

For a :class:`~xembody.robots.config.RobotConfig` the TCP pose in the canonical base frame is::

    T_canonical_tcp = T_canonical_urdfbase @ FK_urdf(base_link -> ee_link)(q) @ T_ee_tcp

Joint vectors ``q`` are ordered as ``config.joint_names`` (mapped by name onto the URDF chain).
Everything is vectorized over a leading batch axis ``T``; an unbatched input ``q  # (dof,)`` gives
an unbatched output (``(4, 4)``, ``(6, dof)``), a batched one ``q  # (T, dof)`` a batched output.

This module imports torch and pytorch-kinematics at import time; ``xembody.robots`` does not import
it eagerly (import it as ``xembody.robots.kinematics``).
"""

from __future__ import annotations

import contextlib
import io
import threading
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from xembody.errors import KinematicsError, URDFError
from xembody.robots.config import RobotConfig
from xembody.robots.transforms import matrix_to_quat_xyzw

__all__ = ["IKResult", "Kinematics", "kinematics_for", "rotation_error"]


@dataclass(frozen=True)
class IKResult:
    """Result of :meth:`Kinematics.ik`.

    ``q  # (T, dof)`` joint positions (config order), ``converged  # (T,) bool``,
    ``pos_err  # (T,)`` metres and ``rot_err  # (T,)`` radians of the final TCP pose against the
    target. Unbatched targets give ``q  # (dof,)`` and 0-d arrays.
    """

    q: np.ndarray
    converged: np.ndarray
    pos_err: np.ndarray
    rot_err: np.ndarray


def _load_chain(config: RobotConfig, dtype: torch.dtype) -> Any:
    import pytorch_kinematics as pk

    path = config.urdf_path
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise URDFError(
            f"robot {config.name!r}, field 'urdf': cannot read URDF {str(path)!r} ({exc})"
        ) from None
    # the URDF parser reports unknown tags/attributes (e.g. <dynamics D=...>) on stderr
    with warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
        warnings.simplefilter("ignore")
        try:
            full = pk.build_chain_from_urdf(data)
        except Exception as exc:  # the URDF parser raises many kinds of errors
            raise URDFError(f"{path}: cannot parse URDF ({type(exc).__name__}: {exc})") from None
    links = list(full.get_frame_names(exclude_fixed=False))
    for field_name in ("base_link", "ee_link"):
        link = getattr(config, field_name)
        if link not in links:
            from xembody.errors import closest

            raise URDFError(
                f"robot {config.name!r}, field {field_name!r}: link {link!r} not found in "
                f"{path}{closest(link, links)}; links: {', '.join(links)}"
            )
    try:
        chain = pk.SerialChain(full, config.ee_link, config.base_link)
    except (ValueError, KeyError, IndexError) as exc:
        raise URDFError(
            f"robot {config.name!r}: no serial chain from base_link {config.base_link!r} to "
            f"ee_link {config.ee_link!r} in {path} ({exc})"
        ) from None
    return chain.to(dtype=dtype)


def rotation_error(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Geodesic angle in radians between rotations ``R_a, R_b  # (..., 3, 3)`` -> ``(...)``."""
    R = np.einsum("...ji,...jk->...ik", R_a, R_b)  # R_a^T R_b
    q = matrix_to_quat_xyzw(R)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., :3], axis=-1), np.abs(q[..., 3]))


def _rotvec(R: np.ndarray) -> np.ndarray:
    """Axis-angle vectors ``(..., 3)`` of rotations ``R  # (..., 3, 3)`` (angle in [0, pi])."""
    q = matrix_to_quat_xyzw(R)  # qw >= 0
    v, w = q[..., :3], q[..., 3]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, w)
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-300), 2.0 / np.maximum(w, 1e-300))
    return v * scale[..., None]


class Kinematics:
    """Forward kinematics, TCP Jacobian and IK of one robot config (see the module docstring).

    ``dtype`` is the torch dtype the chain is evaluated in; numpy outputs are always float64.
    """

    config: RobotConfig

    def __init__(self, config: RobotConfig, *, dtype: torch.dtype = torch.float64) -> None:
        self.config = config
        self.dtype = dtype
        self._chain = _load_chain(config, dtype)
        chain_names = list(self._chain.get_joint_parameter_names())
        missing = [n for n in config.joint_names if n not in chain_names]
        extra = [n for n in chain_names if n not in config.joint_names]
        if missing or extra:
            parts = []
            if missing:
                parts.append(f"joint_names not in the URDF chain: {missing}")
            if extra:
                parts.append(f"chain joints not in joint_names: {extra}")
            raise KinematicsError(
                f"robot {config.name!r}, field 'joint_names': {'; '.join(parts)} "
                f"(chain {config.base_link!r} -> {config.ee_link!r} in {config.urdf_path} has "
                f"joints {chain_names})"
            )
        #: chain joint i takes config joint _perm[i]
        self._perm = torch.tensor([config.joint_names.index(n) for n in chain_names])
        self.T_canonical_urdfbase = np.array(config.T_canonical_urdfbase.matrix)  # (4, 4)
        self.T_ee_tcp = np.array(config.T_ee_tcp.matrix)  # (4, 4)
        self._T_cu = torch.tensor(self.T_canonical_urdfbase, dtype=dtype)
        self._T_et = torch.tensor(self.T_ee_tcp, dtype=dtype)
        lim = np.array(config.joint_limits, dtype=np.float64)  # (dof, 2)
        self.lower = lim[:, 0]  # (dof,)
        self.upper = lim[:, 1]  # (dof,)

    @property
    def dof(self) -> int:
        return self.config.dof

    # ------------------------------------------------------------------ input checks
    def _check_q(self, q: Any, what: str = "q") -> tuple[np.ndarray, bool]:
        try:
            arr = np.asarray(q, dtype=np.float64)
        except (TypeError, ValueError):
            raise KinematicsError(
                f"{what}: expected a numeric array of shape (dof,) or (T, dof) with "
                f"dof={self.dof}, found {type(q).__name__}"
            ) from None
        if arr.ndim not in (1, 2) or arr.shape[-1] != self.dof:
            raise KinematicsError(
                f"{what}: expected shape ({self.dof},) or (T, {self.dof}) for robot "
                f"{self.config.name!r}, found shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            bad = np.argwhere(~np.isfinite(arr))
            raise KinematicsError(
                f"{what}: expected finite joint positions, found NaN/inf at index "
                f"{tuple(int(i) for i in bad[0])} (shape {arr.shape})"
            )
        batched = arr.ndim == 2
        return (arr if batched else arr[None]), batched

    def _check_torch_q(self, q: torch.Tensor) -> torch.Tensor:
        if not isinstance(q, torch.Tensor):
            raise KinematicsError(f"q: expected a torch.Tensor, found {type(q).__name__}")
        if q.ndim not in (1, 2) or q.shape[-1] != self.dof:
            raise KinematicsError(
                f"q: expected shape ({self.dof},) or (T, {self.dof}) for robot "
                f"{self.config.name!r}, found shape {tuple(q.shape)}"
            )
        if not bool(torch.isfinite(q).all()):
            raise KinematicsError(
                f"q: expected finite joint positions, found NaN/inf (shape {tuple(q.shape)})"
            )
        return q

    # ------------------------------------------------------------------ forward kinematics
    def _chain_q(self, q: torch.Tensor) -> torch.Tensor:
        return q.index_select(-1, self._perm)

    def _fk_ee(self, q: torch.Tensor) -> torch.Tensor:
        """``T_urdfbase_ee  # (T, 4, 4)`` from ``q  # (T, dof)`` (config order, chain dtype)."""
        out = self._chain.forward_kinematics(self._chain_q(q))
        return out.get_matrix()

    def fk_torch(self, q: torch.Tensor) -> torch.Tensor:
        """Differentiable ``T_canonical_tcp  # (T, 4, 4)`` from ``q  # (T, dof)`` (or unbatched)."""
        q = self._check_torch_q(q)
        batched = q.ndim == 2
        qb = (q if batched else q[None]).to(self.dtype)
        if qb.shape[0] == 0:
            return torch.zeros((0, 4, 4), dtype=self.dtype)
        T = self._T_cu @ self._fk_ee(qb) @ self._T_et
        return T if batched else T[0]

    def fk(self, q: np.ndarray) -> np.ndarray:
        """``T_canonical_tcp  # (T, 4, 4)`` float64 from ``q  # (T, dof)``; ``(dof,)`` -> ``(4, 4)``."""
        qb, batched = self._check_q(q)
        if qb.shape[0] == 0:
            return np.zeros((0, 4, 4))
        with torch.no_grad():
            T = self._T_cu @ self._fk_ee(torch.as_tensor(qb, dtype=self.dtype)) @ self._T_et
        out = T.detach().cpu().numpy().astype(np.float64)
        return out if batched else out[0]

    # ------------------------------------------------------------------ Jacobian
    def _jacobian_and_fk(self, qb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TCP Jacobian ``(T, 6, dof)`` and pose ``(T, 4, 4)`` in the canonical frame."""
        with torch.no_grad():
            th = self._chain_q(torch.as_tensor(qb, dtype=self.dtype))
            J_chain, T_ee = self._chain.jacobian(th, ret_eef_pose=True)  # base frame, chain order
        J_chain = J_chain.cpu().numpy().astype(np.float64)  # (T, 6, dof)
        T_ee = T_ee.cpu().numpy().astype(np.float64)  # T_urdfbase_ee (T, 4, 4)
        J = np.empty_like(J_chain)
        J[:, :, self._perm.numpy()] = J_chain  # columns in config order
        T_base_tcp = T_ee @ self.T_ee_tcp
        r = T_base_tcp[:, :3, 3] - T_ee[:, :3, 3]  # (T, 3) lever arm ee -> tcp, base frame
        Jv = J[:, :3, :] + np.cross(J[:, 3:, :], r[:, :, None], axis=1)
        R_cu = self.T_canonical_urdfbase[:3, :3]
        J_can = np.concatenate([R_cu @ Jv, R_cu @ J[:, 3:, :]], axis=1)
        return J_can, self.T_canonical_urdfbase @ T_base_tcp

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric TCP Jacobian ``(T, 6, dof)``: rows ``[v; w]`` in the canonical frame.

        ``v`` is the TCP origin's linear velocity, ``w`` the angular velocity, both expressed in
        the canonical base frame; ``q  # (T, dof)`` or ``(dof,)`` (then ``(6, dof)``).
        """
        qb, batched = self._check_q(q)
        if qb.shape[0] == 0:
            return np.zeros((0, 6, self.dof))
        J, _ = self._jacobian_and_fk(qb)
        return J if batched else J[0]

    # ------------------------------------------------------------------ inverse kinematics
    def ik(
        self,
        T_target: np.ndarray,
        q0: np.ndarray,
        *,
        max_iters: int = 100,
        tol_pos: float = 1e-5,
        tol_rot: float = 1e-4,
        damping: float = 1e-3,
    ) -> IKResult:
        """Batched damped-least-squares IK for ``T_target  # (T, 4, 4)`` (canonical TCP poses).

        ``q0  # (T, dof)`` or ``(dof,)`` (shared by all targets) is the start. Each iteration
        solves ``dq = Jᵀ (J Jᵀ + λ²·I)⁻¹ e`` with ``e = [p_err; rotvec_err]`` (canonical frame)
        and the error-scaled damping ``λ² = damping² + |e|²`` (Sugihara's Levenberg-Marquardt
        choice: robust far from the target and near singularities, fast close to it) for the rows
        not yet converged, limits each step to 0.5 rad per joint, and clips ``q`` to the joint
        limits. A row converges when its position
        error is <= ``tol_pos`` metres and its rotation error <= ``tol_rot`` radians.
        """
        T_arr = np.asarray(T_target, dtype=np.float64)
        if T_arr.ndim not in (2, 3) or T_arr.shape[-2:] != (4, 4):
            raise KinematicsError(
                f"T_target: expected shape (4, 4) or (T, 4, 4), found shape {T_arr.shape}"
            )
        if not np.all(np.isfinite(T_arr)):
            raise KinematicsError("T_target: expected finite poses, found NaN/inf")
        batched = T_arr.ndim == 3
        Tb = T_arr if batched else T_arr[None]
        n = Tb.shape[0]
        q0b, _ = self._check_q(q0, "q0")
        if q0b.shape[0] == 1:
            q0b = np.repeat(q0b, n, axis=0)
        elif q0b.shape[0] != n:
            raise KinematicsError(
                f"q0: expected shape ({self.dof},) or ({n}, {self.dof}) to match T_target, "
                f"found shape {q0b.shape}"
            )
        for name, val in (("max_iters", max_iters), ("tol_pos", tol_pos), ("tol_rot", tol_rot)):
            if not (np.isfinite(val) and val >= 0):
                raise KinematicsError(f"{name}: expected a number >= 0, found {val!r}")
        if not (np.isfinite(damping) and damping >= 0):
            raise KinematicsError(f"damping: expected a number >= 0, found {damping!r}")

        q = np.clip(q0b, self.lower, self.upper)
        p_t, R_t = Tb[:, :3, 3], Tb[:, :3, :3]
        eye6 = np.eye(6)

        def errors(rows: np.ndarray, T_cur: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            e_p = p_t[rows] - T_cur[:, :3, 3]
            e_r = _rotvec(np.einsum("tij,tkj->tik", R_t[rows], T_cur[:, :3, :3]))  # R_t R_cur^T
            return e_p, e_r

        active = np.arange(n)
        pos_err = np.zeros(n)
        rot_err = np.zeros(n)
        converged = np.zeros(n, dtype=bool)
        for it in range(int(max_iters) + 1):
            if active.size == 0:
                break
            J, T_cur = self._jacobian_and_fk(q[active])
            e_p, e_r = errors(active, T_cur)
            pos_err[active] = np.linalg.norm(e_p, axis=-1)
            rot_err[active] = np.linalg.norm(e_r, axis=-1)
            done = (pos_err[active] <= tol_pos) & (rot_err[active] <= tol_rot)
            converged[active[done]] = True
            active, J = active[~done], J[~done]
            e = np.concatenate([e_p, e_r], axis=-1)[~done]  # (A, 6)
            if active.size == 0 or it == max_iters:
                break
            lam = damping**2 + np.sum(e * e, axis=-1)  # (A,) error-scaled damping
            JJt = J @ np.swapaxes(J, 1, 2) + lam[:, None, None] * eye6
            dq = np.einsum("aji,aj->ai", J, np.linalg.solve(JJt, e[:, :, None])[..., 0])
            # limit the step so that one linearization is not trusted too far
            step = np.max(np.abs(dq), axis=-1, keepdims=True)
            dq = dq * np.minimum(1.0, 0.5 / np.maximum(step, 1e-12))
            q[active] = np.clip(q[active] + dq, self.lower, self.upper)
        if batched:
            return IKResult(q=q, converged=converged, pos_err=pos_err, rot_err=rot_err)
        return IKResult(q=q[0], converged=converged[0], pos_err=pos_err[0], rot_err=rot_err[0])


_CACHE: dict[tuple[RobotConfig, str], Kinematics] = {}
_CACHE_LOCK = threading.Lock()


def kinematics_for(config: RobotConfig) -> Kinematics:
    """The (cached) :class:`Kinematics` of ``config``; one per (config, URDF path)."""
    key = (config, str(config.urdf_path))
    with _CACHE_LOCK:
        kin = _CACHE.get(key)
        if kin is None:
            kin = Kinematics(config)
            _CACHE[key] = kin
        return kin
