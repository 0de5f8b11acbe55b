"""URDF forward kinematics, TCP Jacobian and batched inverse kinematics, in float64 numpy.

For a :class:`~xembody.robots.config.RobotConfig` the TCP pose in the canonical base frame is::

    T_canonical_tcp = T_canonical_urdfbase @ FK_urdf(base_link -> ee_link)(q) @ T_ee_tcp

Joint vectors ``q`` are ordered as ``config.joint_names`` (mapped by name onto the URDF chain).
Everything is vectorized over a leading batch axis ``T``; an unbatched input ``q  # (dof,)`` gives
an unbatched output (``(4, 4)``, ``(6, dof)``), a batched one ``q  # (T, dof)`` a batched output.

How it is computed: the chain is the one URDF model's (:func:`~xembody.robots.urdf_model.
load_urdf`, float64). All fixed transforms between two moving joints (fixed joints, joint
origins, the canonical base transform, the TCP offset) are folded into one constant per joint
(:class:`FoldedChain`), and each joint frame is turned by a constant rotation so that its axis is
its z axis; a revolute joint then only mixes two columns of the running pose with ``cos q,
sin q`` and a prismatic one adds ``q`` times one column. Poses are kept column-major over the
batch (``(4 columns, 3 rows, T)``), so each constant is one matrix product over all ``T`` states
and there is no per-state Python loop. Rotations are orthonormal to float64 round-off (~1e-15);
the tests compare against MuJoCo's own URDF import to 1e-12 and against pytorch-kinematics (a
test reference only: float32 URDF parsing, ~1e-7; docs/kinematics.md has the numbers).

:class:`FoldedChain` is also what URDF validation runs for reach and the action mask. This module
imports neither torch nor pytorch-kinematics; ``xembody.robots`` does not import it eagerly
(import it as ``xembody.robots.kinematics``).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from xembody.errors import KinematicsError, URDFError, closest
from xembody.robots.config import RobotConfig
from xembody.robots.transforms import matrix_to_rotvec
from xembody.robots.urdf_model import UrdfChain, load_urdf

__all__ = ["FoldedChain", "IKResult", "Kinematics", "kinematics_for"]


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


# ---------------------------------------------------------------------------- folded chain
def _z_to_axis(axis: np.ndarray) -> np.ndarray:
    """A rotation ``B  # (3, 3)`` with ``B @ e_z == axis`` (exact signed permutation if possible)."""
    for i in range(3):
        for sign in (1.0, -1.0):
            if np.array_equal(axis, sign * np.eye(3)[i]):
                # columns (e_{i+1}, e_{i+2}, sign e_i) up to a sign keeping det = +1
                B = np.zeros((3, 3))
                B[i, 2] = sign
                B[(i + 1) % 3, 0] = 1.0
                B[(i + 2) % 3, 1] = sign
                return B
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    x = np.cross(helper, axis)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(axis, x), axis], axis=1)


@dataclass(frozen=True, eq=False)
class FoldedChain:
    """A :class:`~xembody.robots.urdf_model.UrdfChain` as constants between its moving joints.

    The running pose ``G  # (4, 3, T)`` holds the columns of ``T_prefix_frame[:3, :]``.
    ``first  # (4, 3)`` is the pose before the first joint's motion (columns of the 3x4 top),
    ``steps[j]  # (4, 4)`` is ``C_jᵀ`` for joint ``j >= 1`` (``G <- steps[j] @ G``), ``tail``
    likewise after the last joint. In every joint's (rotated) frame the axis is z. Joint vectors
    are in chain order, ``q  # (n, T)``.
    """

    names: tuple[str, ...]  # moving joints, chain order
    prismatic: tuple[bool, ...]
    first: np.ndarray
    steps: tuple[np.ndarray, ...]  # len(names) - 1
    tail: np.ndarray

    @classmethod
    def of(
        cls,
        chain: UrdfChain,
        T_prefix: np.ndarray | None = None,
        T_suffix: np.ndarray | None = None,
    ) -> FoldedChain:
        """Fold ``T_prefix @ chain(q) @ T_suffix`` (both ``(4, 4)``, default identity)."""
        names: list[str] = []
        prismatic: list[bool] = []
        consts: list[np.ndarray] = []  # 4x4 between moving joints: consts[0] before joint 0
        acc = np.eye(4) if T_prefix is None else np.array(T_prefix, dtype=np.float64)
        for joint in chain.joints:
            acc = acc @ joint.origin
            if not joint.moving:
                continue
            B = np.eye(4)
            B[:3, :3] = _z_to_axis(joint.axis)
            consts.append(acc @ B)
            acc = B.T.copy()  # undo the axis rotation after the joint's motion
            names.append(joint.name)
            prismatic.append(joint.type == "prismatic")
        tail = acc if T_suffix is None else acc @ np.asarray(T_suffix, dtype=np.float64)
        if not consts:  # no moving joint: the whole chain is one constant
            return cls((), (), tail[:3, :].T.copy(), (), np.eye(4))
        return cls(
            names=tuple(names),
            prismatic=tuple(prismatic),
            first=consts[0][:3, :].T.copy(),
            steps=tuple(C.T.copy() for C in consts[1:]),
            tail=tail.T.copy(),
        )

    def _columns(
        self, q: np.ndarray, frames: list[tuple[np.ndarray, np.ndarray]] | None = None
    ) -> np.ndarray:
        """``G  # (4, 3, T)`` (columns of the end pose's 3x4 top) from ``q  # (n, T)``.

        When ``frames`` is a list, each moving joint's ``(axis, origin)``, both ``(3, T)`` in the
        prefix frame, is appended to it.
        """
        n = q.shape[1]
        cos, sin = np.cos(q), np.sin(q)
        G = np.empty((4, 3, n))
        G[...] = self.first[:, :, None]
        for j, prismatic in enumerate(self.prismatic):
            if j > 0:
                G = (self.steps[j - 1] @ G.reshape(4, 3 * n)).reshape(4, 3, n)
            if frames is not None:
                frames.append((G[2].copy(), G[3].copy()))
            if prismatic:
                G[3] += q[j] * G[2]
            else:
                c, s = cos[j], sin[j]
                g0, g1 = G[0], G[1]
                new0 = c * g0
                new0 += s * g1
                g1 *= c
                g1 -= s * g0
                G[0] = new0
        return (self.tail @ G.reshape(4, 3 * n)).reshape(4, 3, n)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """End poses ``(T, 4, 4)`` from chain-order joint positions ``q  # (n, T)``."""
        return _columns_to_matrix(self._columns(q))

    def fk_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Geometric Jacobians ``(T, 6, n)`` (rows ``[v; w]``, columns in chain order) of the end
        frame's origin, in the prefix frame, and the end poses ``(T, 4, 4)``; ``q  # (n, T)``."""
        frames: list[tuple[np.ndarray, np.ndarray]] = []
        G = self._columns(q, frames)
        p_end = G[3]  # (3, T)
        J = np.zeros((q.shape[1], 6, len(self.names)))
        for i, ((z, p), prismatic) in enumerate(zip(frames, self.prismatic, strict=True)):
            if prismatic:
                J[:, :3, i] = z.T
            else:
                J[:, :3, i] = np.cross(z, p_end - p, axis=0).T
                J[:, 3:, i] = z.T
        return J, _columns_to_matrix(G)


def _columns_to_matrix(G: np.ndarray) -> np.ndarray:
    """``(T, 4, 4)`` homogeneous matrices from columns ``G  # (4, 3, T)``."""
    n = G.shape[2]
    T = np.zeros((n, 4, 4))
    T[:, :3, :] = G.transpose(2, 1, 0)
    T[:, 3, 3] = 1.0
    return T


class Kinematics:
    """Forward kinematics, TCP Jacobian and IK of one robot config (see the module docstring).

    :meth:`fk`, :meth:`jacobian` and :meth:`ik` are float64 numpy. ``chain`` is the URDF chain
    ``base_link -> ee_link`` it computes.
    """

    config: RobotConfig
    chain: UrdfChain

    def __init__(self, config: RobotConfig) -> None:
        self.config = config
        self.T_canonical_urdfbase = np.array(config.T_canonical_urdfbase.matrix)  # (4, 4)
        self.T_ee_tcp = np.array(config.T_ee_tcp.matrix)  # (4, 4)
        try:
            model = load_urdf(config.urdf_path)
        except URDFError as exc:
            raise URDFError(
                f"robot {config.name!r}, field 'urdf': cannot read URDF: {exc}"
            ) from None
        for field_name in ("base_link", "ee_link"):
            link = getattr(config, field_name)
            if link not in model.links:
                raise URDFError(
                    f"robot {config.name!r}, field {field_name!r}: link {link!r} not found in "
                    f"{model.path}{closest(link, model.links)}; links: {', '.join(model.links)}"
                )
        try:
            self.chain = model.chain(config.base_link, config.ee_link)
        except URDFError as exc:
            raise URDFError(f"robot {config.name!r}: {exc}") from None
        folded = FoldedChain.of(self.chain, self.T_canonical_urdfbase, self.T_ee_tcp)
        chain_names = list(folded.names)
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
        self._folded = folded
        #: chain joint i takes config joint _perm[i]
        self._perm = np.array([config.joint_names.index(n) for n in chain_names], dtype=np.intp)
        self._identity_perm = bool(np.array_equal(self._perm, np.arange(len(chain_names))))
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

    def _chain_q(self, qb: np.ndarray) -> np.ndarray:
        """``(n, T)`` chain-order joint positions from ``qb  # (T, dof)`` config order."""
        return np.ascontiguousarray((qb if self._identity_perm else qb[:, self._perm]).T)

    # ------------------------------------------------------------------ forward kinematics
    def fk(self, q: np.ndarray) -> np.ndarray:
        """``T_canonical_tcp  # (T, 4, 4)`` float64 from ``q  # (T, dof)``; ``(dof,)`` -> ``(4, 4)``."""
        qb, batched = self._check_q(q)
        if qb.shape[0] == 0:
            return np.zeros((0, 4, 4))
        out = self._folded.fk(self._chain_q(qb))
        return out if batched else out[0]

    # ------------------------------------------------------------------ Jacobian
    def _jacobian_and_fk(self, qb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """TCP Jacobian ``(T, 6, dof)`` (config order) and pose ``(T, 4, 4)``, canonical frame."""
        J_chain, T = self._folded.fk_and_jacobian(self._chain_q(qb))
        J = np.empty_like(J_chain)
        J[:, :, self._perm] = J_chain
        return J, T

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
            e_r = matrix_to_rotvec(
                np.einsum("tij,tkj->tik", R_t[rows], T_cur[:, :3, :3])
            )  # R_t R_cur^T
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
