"""The simulator's own reading of a robosuite robot: its MuJoCo model, grip site and finger pads.

This is what the URDF kinematics are checked against (docs/conventions.md: the simulator's reading is the
reference, never the source of the 8-D state). :class:`SimReference` builds the robot the way
robosuite builds it for a task (a ``Lift`` environment: the robot on its default mount in front of
the table, default gripper unless told otherwise; no renderer, no cameras, no initialization
noise, soft resets) and keeps the raw ``mujoco.MjModel`` plus its own ``mujoco.MjData``.

Frames:

- world: MuJoCo's world frame.
- canonical (docs/conventions.md): origin at the robot's base mount (the ``robot0_base`` body origin),
  z up (world z), x the horizontal direction from the base toward the table centre, y = z × x.
  ``T_world_canonical`` is measured from the sim, and :attr:`SimReference.base_frame_check`
  reports how the base body's own axes compare with it.
- grip site: robosuite's ``gripper0_right_grip_site`` (the grasp point between the fingers).

The reading types and the pose readings every MuJoCo reference shares live in
:mod:`xembody.sim.readings` (re-exported here).

Importing this module imports no simulator; building a :class:`SimReference` imports robosuite.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from xembody.errors import EnvError, closest
from xembody.sim.readings import (
    BaseFrameCheck,
    GripperGeometry,
    GripperRange,
    MujocoArmReadings,
    TCPAxes,
    _unit,
    tcp_axes_from_geometry,
)

__all__ = [
    "ROBOSUITE_ROBOTS",
    "BaseFrameCheck",
    "GripperGeometry",
    "GripperRange",
    "SimReference",
    "TCPAxes",
    "sim_reference",
    "tcp_axes_from_geometry",
]

#: Registry key -> robosuite robot name, for the seven built-in arms.
ROBOSUITE_ROBOTS: dict[str, str] = {
    "panda": "Panda",
    "ur5e": "UR5e",
    "kinova3": "Kinova3",
    "iiwa": "IIWA",
    "jaco": "Jaco",
    "sawyer": "Sawyer",
    "xarm7": "XArm7",
}

ROBOT_PREFIX = "robot0_"
GRIPPER_PREFIX = "gripper0_right_"
BASE_BODY = "robot0_base"
GRIP_SITE = "gripper0_right_grip_site"


class SimReference(MujocoArmReadings):
    """One robosuite robot in its ``Lift`` environment, posed joint by joint (see module doc).

    ``robot`` is the robosuite robot name (``"Panda"``), ``gripper`` a robosuite gripper name or
    ``"default"``.
    """

    def __init__(self, robot: str, gripper: str = "default") -> None:
        from xembody.sim.runtime import import_robosuite

        suite = import_robosuite()
        import mujoco

        self._mujoco = mujoco
        valid = sorted(suite.ALL_ROBOTS) if hasattr(suite, "ALL_ROBOTS") else []
        if valid and robot not in valid:
            raise EnvError(
                f"simulator.robot: unknown robosuite robot {robot!r}{closest(robot, valid)}"
            )
        try:
            self.env = suite.make(
                "Lift",
                robots=robot,
                gripper_types=gripper,
                has_renderer=False,
                has_offscreen_renderer=False,
                use_camera_obs=False,
                ignore_done=True,
                # deterministic, cheap resets: no random joint noise, no model rebuild
                initialization_noise=None,
                hard_reset=False,
            )
        except Exception as exc:  # robosuite raises bare Exceptions for unknown grippers etc.
            raise EnvError(
                f"simulator: cannot build robosuite Lift with robot {robot!r} and gripper "
                f"{gripper!r} ({type(exc).__name__}: {exc})"
            ) from None
        self.robot = robot
        r = self.env.robots[0]
        self.gripper_model = r.gripper["right"]
        self.gripper = type(self.gripper_model).__name__
        self.model: Any = self.env.sim.model._model
        self.data: Any = mujoco.MjData(self.model)
        self.data.qpos[:] = self.env.sim.data._data.qpos
        m = self.model
        self.arm_joints: tuple[str, ...] = tuple(r.robot_joints)
        self.gripper_joints: tuple[str, ...] = tuple(self.gripper_model.joints)
        self.init_qpos = np.array(r.init_qpos, dtype=np.float64)  # (dof,)
        self._arm_qadr = np.array([m.jnt_qposadr[self._id("joint", j)] for j in self.arm_joints])
        self._arm_jid = np.array([self._id("joint", j) for j in self.arm_joints])
        self.ee_body = r.robot_model.eef_name["right"]  # e.g. robot0_right_hand
        self.gripper_root_body = self.gripper_model.root_body
        self._site = self._id("site", GRIP_SITE)
        self._base = self._id("body", BASE_BODY)
        self.left_pad_geoms = self._pad_geoms("left")
        self.right_pad_geoms = self._pad_geoms("right")
        self._left_pads = [self._id("geom", g) for g in self.left_pad_geoms]
        self._right_pads = [self._id("geom", g) for g in self.right_pad_geoms]
        self._gripper_root = self._id("body", self.gripper_root_body)
        self._gripper_action = r._action_split_indexes["right_gripper"]
        self._gripper_qadr = np.array(
            [m.jnt_qposadr[self._id("joint", j)] for j in self.gripper_joints]
        )
        self._open_qpos: np.ndarray | None = None
        self.T_world_canonical, self.base_frame_check = self._canonical_frame()

    # ------------------------------------------------------------------ helpers
    def _missing(self, kind: str, name: str) -> str:
        return f"robosuite {self.robot}: no {kind} named {name!r} in the MuJoCo model"

    @property
    def _q_owner(self) -> str:
        return f"robosuite {self.robot}"

    def _pad_geoms(self, side: str) -> tuple[str, ...]:
        """The gripper's ``<side>_fingerpad`` geoms (robosuite's ``important_geoms``).

        Where robosuite names geoms the model does not have (robosuite 1.5's XArm7Gripper lists
        ``finger1_pad_collision``; its model has ``left_finger_pad_1``...), fall back to the
        gripper geoms whose name starts with ``<side>_`` and contains ``pad``.
        """
        mujoco = self._mujoco
        listed = tuple(self.gripper_model.important_geoms.get(f"{side}_fingerpad", ()))
        geom = mujoco.mjtObj.mjOBJ_GEOM
        if listed and all(mujoco.mj_name2id(self.model, geom, g) >= 0 for g in listed):
            return listed
        names = [str(mujoco.mj_id2name(self.model, geom, i)) for i in range(self.model.ngeom)]
        found = tuple(
            n
            for n in names
            if n.startswith(GRIPPER_PREFIX + side + "_") and "pad" in n[len(GRIPPER_PREFIX) :]
        )
        if not found:
            raise EnvError(
                f"robosuite {self.robot} + {self.gripper}: no {side} finger-pad geoms "
                f"(important_geoms lists {list(listed)}, none named {side}_*pad*)"
            )
        return found

    def _canonical_frame(self) -> tuple[np.ndarray, BaseFrameCheck]:
        m, d = self.model, self.data
        self._mujoco.mj_kinematics(m, d)
        p_base = d.xpos[self._base].copy()
        R_base = d.xmat[self._base].reshape(3, 3).copy()
        table = int(self._mujoco.mj_name2id(m, self._mujoco.mjtObj.mjOBJ_BODY, "table"))
        fwd = d.xpos[table] - p_base if table >= 0 else R_base[:, 0].copy()
        fwd[2] = 0.0
        x = _unit(fwd)
        z = np.array([0.0, 0.0, 1.0])
        y = np.cross(z, x)
        T = np.eye(4)
        T[:3, :3] = np.stack([x, y, z], axis=1)
        T[:3, 3] = p_base
        dir_c = T[:3, :3].T @ _unit((d.xpos[table] - p_base) if table >= 0 else R_base[:, 0].copy())
        check = BaseFrameCheck(
            base_x_angle_deg=float(np.degrees(np.arccos(np.clip(R_base[:, 0] @ x, -1, 1)))),
            base_z_angle_deg=float(np.degrees(np.arccos(np.clip(R_base[:, 2] @ z, -1, 1)))),
            table_direction=tuple(float(v) for v in dir_c),  # type: ignore[arg-type]
            table_found=table >= 0,
        )
        return T, check

    def _pad_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = self.data
        return (
            d.geom_xpos[self._left_pads].mean(axis=0),
            d.geom_xpos[self._right_pads].mean(axis=0),
            d.xpos[self._gripper_root].copy(),
        )

    # ------------------------------------------------------------------ readings
    def open_gripper_qpos(self) -> np.ndarray:
        """Gripper joint positions ``(n_gripper_joints,)`` with the gripper driven fully open.

        Measured once (robosuite control steps with the open command until the first gripper
        joint settles) and cached; :meth:`gripper_geometry` poses the fingers with it.
        """
        if self._open_qpos is None:
            self._drive_gripper(-1.0)
            sim_qpos = self.env.sim.data._data.qpos
            self._open_qpos = np.array(sim_qpos[self._gripper_qadr], dtype=np.float64)
            self.env.reset()
            self.data.qpos[:] = self.env.sim.data._data.qpos
        return self._open_qpos.copy()

    def _drive_gripper(self, cmd: float, max_steps: int = 400, settle: float = 1e-4) -> None:
        env = self.env
        start, end = self._gripper_action
        action = np.zeros(env.action_dim)
        action[start:end] = cmd
        sim_data = env.sim.data._data
        adr = self._gripper_qadr[0]
        last = float(sim_data.qpos[adr])
        for i in range(1, max_steps + 1):
            env.step(action)
            if i % 10 == 0:
                now = float(sim_data.qpos[adr])
                if abs(now - last) < settle:
                    break
                last = now

    def gripper_geometry(
        self, q: np.ndarray, *, open_gripper: bool = True, gripper_qpos: np.ndarray | None = None
    ) -> GripperGeometry:
        """Approach and closing directions from the finger pads (canonical frame) at ``q``.

        The fingers are posed at ``gripper_qpos`` (the first gripper joints, in order) when
        given, else fully open (:meth:`open_gripper_qpos`) unless ``open_gripper`` is false
        (then they keep their current positions).
        """
        qb = self._check_q(q)
        if gripper_qpos is not None:
            g = np.asarray(gripper_qpos, dtype=np.float64)
            self.data.qpos[self._gripper_qadr[: len(g)]] = g
        elif open_gripper:
            self.data.qpos[self._gripper_qadr] = self.open_gripper_qpos()
        return self._geometry(qb)

    def pad_width(self, closing_site: np.ndarray) -> float:
        """Opening in metres between the finger pads along ``closing_site  # (3,)``.

        ``closing_site`` is a unit vector in the grip-site frame pointing from the left pads to
        the right pads. The width is the smallest gap between a left and a right pad box measured
        along that axis (inner face to inner face), clipped at 0 (fingers that touch or cross).
        Uses the current ``data`` (call after posing).
        """
        d, m = self.data, self.model
        c = d.site_xmat[self._site].reshape(3, 3) @ np.asarray(closing_site, dtype=np.float64)
        best = np.inf
        for a in self._left_pads:
            for b in self._right_pads:
                h = 0.0
                for g in (a, b):
                    if int(m.geom_type[g]) != int(self._mujoco.mjtGeom.mjGEOM_BOX):
                        raise EnvError(
                            f"robosuite {self.robot}: finger pad geom {self.name('geom', g)!r} "
                            "is not a box; pad width is defined for box pads"
                        )
                    R = d.geom_xmat[g].reshape(3, 3)
                    h += float(np.abs(R.T @ c) @ m.geom_size[g])
                best = min(best, float((d.geom_xpos[b] - d.geom_xpos[a]) @ c) - h)
        return max(best, 0.0)

    def measure_gripper_range(
        self, closing_site: np.ndarray, *, max_steps: int = 400, settle: float = 1e-4
    ) -> GripperRange:
        """Drive the gripper fully open, then fully closed (arm command zero, nothing grasped).

        Each phase runs robosuite control steps until the first gripper joint moves less than
        ``settle`` over 10 steps (at most ``max_steps``), then reads that joint's position and
        :meth:`pad_width` along ``closing_site``.
        """
        env = self.env
        return self._measure_range(
            (-1.0, 1.0),
            lambda cmd: self._drive_gripper(cmd, max_steps, settle),
            env.reset,
            lambda: env.sim.data._data.qpos,
            lambda: self.pad_width(closing_site),
        )

    def close(self) -> None:
        self.env.close()


@functools.cache
def sim_reference(robot: str, gripper: str = "default") -> SimReference:
    """A cached :class:`SimReference` per (robosuite robot, gripper) in this process."""
    return SimReference(robot, gripper)
