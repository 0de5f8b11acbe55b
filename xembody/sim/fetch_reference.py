"""The simulator's own reading of the gymnasium-robotics Fetch arm (``fetch``): model and grip site.

The counterpart of :mod:`xembody.sim.reference` for the ``gymnasium_robotics`` backend:
what the URDF kinematics of ``fetch`` are checked against, and the one place that says how the
Fetch scenes are built (so that the check, the URDF export and ``xembody.envs.fetch`` simulate the
same robot).

How the Fetch scenes differ from gymnasium-robotics' defaults (both measured, see the report):

- ``n_substeps = 25`` of 2 ms, i.e. 20 Hz control (gymnasium-robotics: 20 substeps, 25 Hz), the
  rate of every other xembody robot;
- the torso lift joint starts at its lower limit ``0.0386`` m instead of ``0`` (outside its own
  range): from ``0`` the joint-limit constraint pushes the torso, and with it the arm's mount, up by
  about 2 mm/s for the first seconds of every episode.

Frames:

- world: MuJoCo's world frame (Fetch's base sits on three damped slide joints; it does not move).
- URDF base: the body ``robot0:torso_lift_link`` (the arm's parent); the exported chain runs from
  it to ``robot0:gripper_link`` through the seven arm joints.
- canonical (docs/conventions.md): origin at the arm's base mount, the ``robot0:shoulder_pan_link``
  origin (where the shoulder pan axis meets the torso top), axes those of the robot base
  (``robot0:base_link``: x forward toward the table, z up; they are the world axes).
- grip site: gymnasium-robotics' ``robot0:grip`` (2 cm in front of the finger-pad centre along the
  approach axis), the point Fetch's observations call the gripper position.

Importing this module imports no simulator; building a :class:`FetchSimReference` imports
gymnasium-robotics (and MuJoCo).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from xembody.errors import EnvError, closest
from xembody.sim.readings import (
    BaseFrameCheck,
    GripperGeometry,
    GripperRange,
    MujocoArmReadings,
    _unit,
)

__all__ = [
    "ARM_JOINTS",
    "BASE_BODY",
    "EE_BODY",
    "FETCH_SCENES",
    "GRIP_SITE",
    "MOUNT_BODY",
    "N_SUBSTEPS",
    "PREFIX",
    "TORSO_QPOS",
    "FetchScene",
    "FetchSimReference",
    "build_fetch_env",
    "fetch_sim_reference",
]

PREFIX = "robot0:"
BASE_BODY = "robot0:torso_lift_link"
MOUNT_BODY = "robot0:shoulder_pan_link"
EE_BODY = "robot0:gripper_link"
ROBOT_BASE_BODY = "robot0:base_link"
WRIST_BODY = "robot0:wrist_roll_link"
GRIP_SITE = "robot0:grip"
ARM_JOINTS: tuple[str, ...] = tuple(
    PREFIX + j
    for j in (
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "upperarm_roll_joint",
        "elbow_flex_joint",
        "forearm_roll_joint",
        "wrist_flex_joint",
        "wrist_roll_joint",
    )
)
GRIPPER_JOINTS: tuple[str, ...] = (
    PREFIX + "r_gripper_finger_joint",
    PREFIX + "l_gripper_finger_joint",
)
#: finger geoms: "left" is the one on the gripper's -y side, as robosuite's left pads
LEFT_PAD, RIGHT_PAD = PREFIX + "l_gripper_finger_link", PREFIX + "r_gripper_finger_link"
TORSO_JOINT = PREFIX + "torso_lift_joint"
TORSO_QPOS = 0.0386
N_SUBSTEPS = 25
#: the Fetch base pose of every gymnasium-robotics Fetch task (slide joints x, y, z)
BASE_SLIDES = {PREFIX + "slide0": 0.405, PREFIX + "slide1": 0.48, PREFIX + "slide2": 0.0}


@dataclass(frozen=True)
class FetchScene:
    """One gymnasium-robotics Fetch task: its MJCF and the ``MujocoFetchEnv`` arguments."""

    name: str
    xml: str
    has_object: bool
    block_gripper: bool
    target_in_the_air: bool
    obj_range: float
    target_range: float
    distance_threshold: float = 0.05
    gripper_extra_height: float = 0.2


FETCH_SCENES: dict[str, FetchScene] = {
    "FetchPickAndPlace": FetchScene(
        "FetchPickAndPlace", "pick_and_place.xml", True, False, True, 0.15, 0.15
    ),
    "FetchReach": FetchScene("FetchReach", "reach.xml", False, True, False, 0.15, 0.15),
}


def build_fetch_env(
    scene: str = "FetchPickAndPlace",
    *,
    width: int = 128,
    height: int = 128,
    render_mode: str | None = None,
) -> Any:
    """A gymnasium-robotics ``MujocoFetchEnv`` for ``scene`` at 20 Hz, torso at its lower limit."""
    try:
        spec = FETCH_SCENES[scene]
    except KeyError:
        raise EnvError(
            f"simulator.robot: expected a Fetch scene, one of {sorted(FETCH_SCENES)}, found "
            f"{scene!r}{closest(scene, FETCH_SCENES)}"
        ) from None
    import contextlib
    import io
    import os
    import warnings

    # gymnasium_robotics prints a notice about its Adroit envs to stderr on import
    with warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
        warnings.simplefilter("ignore")
        import gymnasium_robotics.envs.fetch as fetch_pkg
        from gymnasium_robotics.envs.fetch.fetch_env import MujocoFetchEnv

    class Fetch20Hz(MujocoFetchEnv):  # type: ignore[misc,valid-type]
        metadata = {  # noqa: RUF012 (gymnasium API)
            "render_modes": ["human", "rgb_array", "depth_array"],
            "render_fps": round(1.0 / (0.002 * N_SUBSTEPS)),
        }

    initial_qpos: dict[str, Any] = dict(BASE_SLIDES)
    initial_qpos[TORSO_JOINT] = TORSO_QPOS
    if spec.has_object:
        initial_qpos["object0:joint"] = [1.25, 0.53, 0.4, 1.0, 0.0, 0.0, 0.0]
    xml = os.path.join(os.path.dirname(fetch_pkg.__file__), "..", "assets", "fetch", spec.xml)
    return Fetch20Hz(
        model_path=os.path.abspath(xml),
        has_object=spec.has_object,
        block_gripper=spec.block_gripper,
        n_substeps=N_SUBSTEPS,
        gripper_extra_height=spec.gripper_extra_height,
        target_in_the_air=spec.target_in_the_air,
        target_offset=0.0,
        obj_range=spec.obj_range,
        target_range=spec.target_range,
        distance_threshold=spec.distance_threshold,
        initial_qpos=initial_qpos,
        reward_type="sparse",
        render_mode=render_mode,
        width=width,
        height=height,
    )


class FetchSimReference(MujocoArmReadings):
    """The Fetch arm in its gymnasium-robotics scene, posed joint by joint (see module doc).

    Offers what :func:`xembody.sim.check.check_robot` reads from a robosuite
    :class:`~xembody.sim.reference.SimReference`: ``arm_joints``, ``init_qpos``,
    ``grip_site_poses``, ``gripper_geometry``, ``base_frame_check``; plus ``body_poses``,
    ``joint_ranges`` and ``measure_gripper_range`` for the URDF export.
    """

    def __init__(self, scene: str = "FetchPickAndPlace") -> None:
        import mujoco

        self._mujoco = mujoco
        self.env = build_fetch_env(scene)
        self.env.reset(seed=0)
        self.robot = scene
        self.gripper = "FetchGripper"
        self.model: Any = self.env.model
        self.data: Any = mujoco.MjData(self.model)
        self.data.qpos[:] = self.env.data.qpos
        m = self.model
        self.arm_joints: tuple[str, ...] = ARM_JOINTS
        self.gripper_joints: tuple[str, ...] = GRIPPER_JOINTS
        self._arm_jid = np.array([self._id("joint", j) for j in ARM_JOINTS])
        self._arm_qadr = np.array([m.jnt_qposadr[j] for j in self._arm_jid])
        self._gripper_qadr = np.array([m.jnt_qposadr[self._id("joint", j)] for j in GRIPPER_JOINTS])
        #: the arm joints after gymnasium-robotics' setup (gripper pointing down over the table)
        self.init_qpos = np.array(self.env.data.qpos[self._arm_qadr], dtype=np.float64)
        self.ee_body = EE_BODY
        self.gripper_root_body = WRIST_BODY
        self._site = self._id("site", GRIP_SITE)
        self._left = self._id("geom", LEFT_PAD)
        self._right = self._id("geom", RIGHT_PAD)
        self._wrist = self._id("body", WRIST_BODY)
        self.T_world_canonical, self.base_frame_check = self._canonical_frame()

    def _missing(self, kind: str, name: str) -> str:
        return f"gymnasium-robotics {self.robot}: no {kind} named {name!r}"

    @property
    def _q_owner(self) -> str:
        return "Fetch"

    def _canonical_frame(self) -> tuple[np.ndarray, BaseFrameCheck]:
        m, d = self.model, self.data
        self._mujoco.mj_kinematics(m, d)
        base = self._id("body", ROBOT_BASE_BODY)
        R_base = d.xmat[base].reshape(3, 3).copy()
        T = np.eye(4)
        T[:3, :3] = R_base
        T[:3, 3] = d.xpos[self._id("body", MOUNT_BODY)]
        table = int(self._mujoco.mj_name2id(m, self._mujoco.mjtObj.mjOBJ_BODY, "table0"))
        to_table = (d.xpos[table] - T[:3, 3]) if table >= 0 else R_base[:, 0].copy()
        to_table[2] = 0.0
        z = np.array([0.0, 0.0, 1.0])
        check = BaseFrameCheck(
            base_x_angle_deg=0.0,
            base_z_angle_deg=float(np.degrees(np.arccos(np.clip(R_base[:, 2] @ z, -1, 1)))),
            table_direction=tuple(float(v) for v in R_base.T @ _unit(to_table)),  # type: ignore[arg-type]
            table_found=table >= 0,
        )
        return T, check

    def _pad_points(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = self.data
        return (
            d.geom_xpos[self._left].copy(),
            d.geom_xpos[self._right].copy(),
            d.xpos[self._wrist].copy(),
        )

    def gripper_geometry(
        self, q: np.ndarray, *, open_gripper: bool = True, gripper_qpos: np.ndarray | None = None
    ) -> GripperGeometry:
        """Approach (wrist -> finger-pad midpoint) and closing (left -> right pad) directions.

        Fetch's gripper body origin *is* the finger-pad midpoint, so the approach is measured from
        the wrist roll body instead. Fingers are posed at ``gripper_qpos`` (the first finger
        joints, in order) when given, else fully open (0.05 m each) unless ``open_gripper`` is
        false.
        """
        qb = self._check_q(q)
        if gripper_qpos is not None:
            g = np.asarray(gripper_qpos, dtype=np.float64)
            self.data.qpos[self._gripper_qadr[: len(g)]] = g
        elif open_gripper:
            self.data.qpos[self._gripper_qadr] = 0.05
        return self._geometry(qb)

    def pad_width(self) -> float:
        """Gap in metres between the two finger boxes' inner faces (current ``data``)."""
        d, m = self.data, self.model
        c = _unit(d.geom_xpos[self._right] - d.geom_xpos[self._left])
        h = 0.0
        for g in (self._left, self._right):
            R = d.geom_xmat[g].reshape(3, 3)
            h += float(np.abs(R.T @ c) @ m.geom_size[g])
        return max(float((d.geom_xpos[self._right] - d.geom_xpos[self._left]) @ c) - h, 0.0)

    def measure_gripper_range(self, max_steps: int = 100, settle: float = 1e-5) -> GripperRange:
        """Drive the gripper fully open (+1), then fully closed (-1), arm command zero."""
        env = self.env
        adr = self._gripper_qadr[0]

        def drive(cmd: float) -> None:
            last = float(env.data.qpos[adr])
            for _ in range(max_steps):
                env.step(np.array([0.0, 0.0, 0.0, cmd], dtype=np.float32))
                now = float(env.data.qpos[adr])
                if abs(now - last) < settle:
                    break
                last = now

        return self._measure_range(
            (1.0, -1.0), drive, lambda: env.reset(seed=0), lambda: env.data.qpos, self.pad_width
        )

    def close(self) -> None:
        self.env.close()


@functools.cache
def fetch_sim_reference(scene: str = "FetchPickAndPlace") -> FetchSimReference:
    """A cached :class:`FetchSimReference` per scene in this process."""
    return FetchSimReference(scene)
