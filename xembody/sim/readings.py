"""What a simulator reference reads from a MuJoCo arm, for any backend (no simulator import).

The reading types (:class:`BaseFrameCheck`, :class:`GripperGeometry`, :class:`GripperRange`), the
TCP axes derived from the gripper geometry (:func:`tcp_axes_from_geometry`), and
:class:`MujocoArmReadings`, the pose readings the robosuite reference
(:class:`xembody.sim.reference.SimReference`) and the Fetch reference
(:class:`xembody.sim.fetch_reference.FetchSimReference`) share: the URDF kinematics are checked
against these readings (docs/conventions.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from xembody.errors import EnvError, KinematicsError

__all__ = [
    "BaseFrameCheck",
    "GripperGeometry",
    "GripperRange",
    "MujocoArmReadings",
    "TCPAxes",
    "tcp_axes_from_geometry",
]


@dataclass(frozen=True)
class BaseFrameCheck:
    """How the sim's base body and table sit relative to the canonical frame.

    ``base_x_angle_deg``: angle between the base body's x axis and canonical x (toward the table);
    ``base_z_angle_deg``: angle between the base body's z axis and world up;
    ``table_direction``: unit vector base -> table centre in the canonical frame (x > 0 means the
    table is in front); ``table_found``: whether the env has a ``table`` body.
    """

    base_x_angle_deg: float
    base_z_angle_deg: float
    table_direction: tuple[float, float, float]
    table_found: bool


@dataclass(frozen=True)
class GripperGeometry:
    """Gripper geometry measured in the sim, in the canonical frame, per configuration.

    ``approach  # (T, 3)`` unit vectors from the gripper's root body origin to the midpoint of the
    finger pads; ``closing  # (T, 3)`` unit vectors from the left pad group's centre to the right
    pad group's centre, made orthogonal to ``approach``; ``pad_mid  # (T, 3)`` that midpoint;
    ``site  # (T, 4, 4)`` the grip site pose ``T_canonical_site``.
    """

    approach: np.ndarray
    closing: np.ndarray
    pad_mid: np.ndarray
    site: np.ndarray


@dataclass(frozen=True)
class GripperRange:
    """Gripper driven fully open and fully closed by its actuator (nothing between the fingers).

    ``qpos_open`` / ``qpos_closed``: position of the first gripper joint; ``width_open`` /
    ``width_closed``: :meth:`SimReference.pad_width` in metres at those positions.
    """

    joint: str
    qpos_open: float
    qpos_closed: float
    width_open: float
    width_closed: float


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@dataclass(frozen=True)
class TCPAxes:
    """TCP axes derived from the gripper geometry at one pose (see :func:`tcp_axes_from_geometry`).

    ``R_site_tcp  # (3, 3)``: the TCP axes (columns x, y, z) in the grip-site frame, a signed
    permutation of the site axes; ``closing_site  # (3,)``: the site axis from the left pads to the
    right pads (used to measure the opening); ``approach_residual_deg`` /
    ``closing_residual_deg``: angle between the chosen z / ±y axis and the measured direction.
    """

    R_site_tcp: np.ndarray
    closing_site: np.ndarray
    approach_residual_deg: float
    closing_residual_deg: float

    @property
    def T_site_tcp(self) -> np.ndarray:
        """``(4, 4)``: the TCP in the grip-site frame (same origin, axes ``R_site_tcp``)."""
        T = np.eye(4)
        T[:3, :3] = self.R_site_tcp
        return T


def _snap(v: np.ndarray, exclude: tuple[int, ...] = ()) -> tuple[int, float]:
    """Index and sign of the basis axis nearest the unit vector ``v`` (skipping ``exclude``)."""
    scores = np.abs(v).astype(np.float64)
    scores[list(exclude)] = -1.0
    i = int(np.argmax(scores))
    return i, float(np.sign(v[i]) or 1.0)


def tcp_axes_from_geometry(geometry: GripperGeometry, forward: np.ndarray | None = None) -> TCPAxes:
    """TCP axes from the gripper geometry measured at a reference pose (row 0 of ``geometry``).

    z is the grip-site axis nearest the measured approach direction (gripper root -> pad
    midpoint). y is the remaining site axis nearest the measured closing direction (left pads ->
    right pads). Its sign is the one convention that makes the TCP orientation comparable across
    robots: at the reference pose (the robot's robosuite default pose) the TCP x axis = y × z
    points along ``forward`` (canonical +x), so that a gripper pointing down with fingers closing
    along canonical y reads as 180 deg about canonical x (docs/conventions.md).
    """
    forward = np.array([1.0, 0.0, 0.0]) if forward is None else np.asarray(forward, float)
    R_cs = geometry.site[0, :3, :3]
    a_s = R_cs.T @ geometry.approach[0]
    c_s = R_cs.T @ geometry.closing[0]
    iz, sz = _snap(a_s)
    iy, sy = _snap(c_s, exclude=(iz,))
    z = np.zeros(3)
    z[iz] = sz
    closing = np.zeros(3)
    closing[iy] = sy
    y = closing.copy()
    x = np.cross(y, z)
    along = float((R_cs @ x) @ forward)
    if abs(along) < 0.3:
        raise EnvError(
            f"TCP axes: at the reference pose the TCP x axis is nearly perpendicular to forward "
            f"(cos {along:.2f}); cannot choose the closing-axis sign"
        )
    if along < 0:
        y, x = -y, -x
    R = np.stack([x, y, z], axis=1)
    ang = lambda u, v: float(np.degrees(np.arccos(np.clip(abs(u @ v), -1.0, 1.0))))  # noqa: E731
    return TCPAxes(
        R_site_tcp=R,
        closing_site=closing,
        approach_residual_deg=ang(a_s, z),
        closing_residual_deg=ang(c_s, y),
    )


class MujocoArmReadings:
    """Pose readings shared by the simulator references (robosuite arms and Fetch).

    A subclass sets ``_mujoco``, ``model``, ``data``, ``arm_joints``, ``_arm_jid``, ``_arm_qadr``,
    ``_site`` and ``T_world_canonical``, and defines ``_missing`` (the message for a name not in
    the model), ``_q_owner`` (who the joint positions are for, in errors) and ``_pad_points``
    (the world positions of the left pads, the right pads and the gripper root).
    """

    _mujoco: Any
    model: Any
    data: Any
    arm_joints: tuple[str, ...]
    _arm_jid: np.ndarray
    _arm_qadr: np.ndarray
    _gripper_qadr: np.ndarray
    gripper_joints: tuple[str, ...]
    _site: int
    T_world_canonical: np.ndarray

    def _missing(self, kind: str, name: str) -> str:
        raise NotImplementedError

    @property
    def _q_owner(self) -> str:
        raise NotImplementedError

    def _pad_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _to_canonical(self, p: np.ndarray, R: np.ndarray | None = None) -> np.ndarray:
        """World point ``p  # (3,)`` in the canonical frame ``(3,)``; with ``R``, the pose (4, 4)."""
        Tc = self.T_world_canonical
        pc = Tc[:3, :3].T @ (p - Tc[:3, 3])
        if R is None:
            return pc
        out = np.eye(4)
        out[:3, :3] = Tc[:3, :3].T @ R
        out[:3, 3] = pc
        return out

    def _sync(self, qpos: np.ndarray) -> None:
        """Pose the reading's ``data`` at the simulator's whole ``qpos``."""
        self.data.qpos[:] = qpos
        self._mujoco.mj_kinematics(self.model, self.data)

    def _geometry(self, qb: np.ndarray) -> GripperGeometry:
        """Approach (gripper root -> pad midpoint) and closing (left -> right pads, made
        orthogonal to the approach) directions, and the grip site, at every row of ``qb``."""
        n = qb.shape[0]
        approach, closing, mid = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        site = np.empty((n, 4, 4))
        d = self.data
        for i, qi in enumerate(qb):
            self._pose(qi)
            left, right, root = (self._to_canonical(p) for p in self._pad_points())
            mid[i] = 0.5 * (left + right)
            a = _unit(mid[i] - root)
            c = right - left
            c = _unit(c - (c @ a) * a)
            approach[i], closing[i] = a, c
            site[i] = self._to_canonical(
                d.site_xpos[self._site].copy(), d.site_xmat[self._site].reshape(3, 3).copy()
            )
        return GripperGeometry(approach=approach, closing=closing, pad_mid=mid, site=site)

    def _kind(self, kind: str) -> Any:
        """MuJoCo's object type of ``kind`` (joint, body, site or geom)."""
        return getattr(self._mujoco.mjtObj, f"mjOBJ_{kind.upper()}")

    def _id(self, kind: str, name: str) -> int:
        i = int(self._mujoco.mj_name2id(self.model, self._kind(kind), name))
        if i < 0:
            raise EnvError(self._missing(kind, name))
        return i

    def name(self, kind: str, i: int) -> str:
        """The name of object ``i`` of ``kind`` in the model."""
        return str(self._mujoco.mj_id2name(self.model, self._kind(kind), i))

    def _measure_range(
        self,
        commands: tuple[float, float],
        drive: Callable[[float], None],
        reset: Callable[[], None],
        sim_qpos: Callable[[], np.ndarray],
        width: Callable[[], float],
    ) -> GripperRange:
        """Drive the gripper with ``commands = (open, closed)`` from a reset; read the first
        gripper joint and the pad ``width`` after each, then reset again."""
        reset()
        adr = self._gripper_qadr[0]
        results = {}
        for label, cmd in zip(("open", "closed"), commands, strict=True):
            drive(cmd)
            self._sync(sim_qpos())
            results[label] = (float(sim_qpos()[adr]), width())
        reset()
        self._sync(sim_qpos())
        return GripperRange(
            joint=self.gripper_joints[0],
            qpos_open=results["open"][0],
            qpos_closed=results["closed"][0],
            width_open=results["open"][1],
            width_closed=results["closed"][1],
        )

    def joint_ranges(self) -> list[tuple[float, float] | None]:
        """Arm joint ranges from ``jnt_range`` (radians); ``None`` for unlimited joints."""
        m = self.model
        return [
            (float(m.jnt_range[j, 0]), float(m.jnt_range[j, 1])) if m.jnt_limited[j] else None
            for j in self._arm_jid
        ]

    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        q2 = q[None] if q.ndim == 1 else q
        if q2.ndim != 2 or q2.shape[1] != len(self.arm_joints) or not np.all(np.isfinite(q2)):
            raise KinematicsError(
                f"q: expected finite joint positions of shape (T, {len(self.arm_joints)}) for "
                f"{self._q_owner}, found shape {q.shape}"
            )
        return q2

    def _pose(self, qi: np.ndarray) -> None:
        self.data.qpos[self._arm_qadr] = qi
        self._mujoco.mj_kinematics(self.model, self.data)

    def grip_site_poses(self, q: np.ndarray) -> np.ndarray:
        """``T_canonical_site  # (T, 4, 4)`` of the grip site for arm joints ``q  # (T, dof)``."""
        qb = self._check_q(q)
        out = np.empty((qb.shape[0], 4, 4))
        d = self.data
        for i, qi in enumerate(qb):
            self._pose(qi)
            out[i] = self._to_canonical(
                d.site_xpos[self._site].copy(), d.site_xmat[self._site].reshape(3, 3).copy()
            )
        return out

    def body_poses(self, q: np.ndarray, body: str) -> np.ndarray:
        """``T_canonical_body  # (T, 4, 4)`` of a named body for arm joints ``q  # (T, dof)``."""
        qb = self._check_q(q)
        b = self._id("body", body)
        out = np.empty((qb.shape[0], 4, 4))
        d = self.data
        for i, qi in enumerate(qb):
            self._pose(qi)
            out[i] = self._to_canonical(d.xpos[b].copy(), d.xmat[b].reshape(3, 3).copy())
        return out
