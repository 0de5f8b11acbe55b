"""``FetchEnv``: gymnasium-robotics' Fetch arm (embodiment ``fetch``) in the common spaces.

A second simulator beside robosuite, as a backend of :class:`~xembody.envs.base.SimArmEnv` (the
common spaces, state, bookkeeping and accessors are the base's). The gymnasium-robotics environment is ``self.fetch_env``
(composition; built by :func:`xembody.sim.fetch_reference.build_fetch_env`: 20 Hz, torso at its
lower limit). Tasks:

- ``Lift`` (``xembody/Lift-Fetch-v0``) on ``FetchPickAndPlace``: success when the block's centre
  is more than :data:`LIFT_HEIGHT` (4 cm) above where it rested after the reset (the pick-and-place
  goal is not used and its marker is hidden; the block is coloured red like robosuite's cube);
  same instruction and horizon as robosuite's Lift.
- ``Reach`` (``xembody/Reach-Fetch-v0``) on ``FetchReach``: success when the grip site is within
  Fetch's 5 cm of the goal; ``object_state`` is the goal position (identity orientation).

Observation (``Dict``), as the robosuite environments:

- ``image``: uint8 ``(H, W, 3)``, upright, Fetch's ``external_camera_0`` (fixed on the base,
  looking back at the robot over the table); ``wrist_image``: **zeros** — xembody's Fetch has no
  wrist camera (``has_wrist_camera`` false; recordings leave it out, so datasets mark
  ``has_wrist_image`` false). The MJCF does carry a ``gripper_camera_rgb``; ``wrist_camera=True``
  renders it as ``wrist_image`` instead;
- ``state``  # (8,) float32: TCP pose in the canonical frame by URDF FK of ``joint_state`` and the
  finger gap in metres (registry gripper map of the right finger joint);
- ``joint_state``  # (7,) float32: the seven arm joints (registry order);
- ``object_state``  # (7,) float32: block (Lift) or goal (Reach) pose in the canonical frame.

Action: ``Box([-1]*6 + [0], [1]*7)`` (docs/conventions.md, 0.05 m per unit). Fetch's native action is 4-D
``[dx, dy, dz, gripper]``: a mocap target ``0.05 m * d`` away from the gripper body, orientation
pulled toward "pointing down" by Fetch itself. The rotation dims of the common action are ignored
(the registry's ``action_mask`` masks them). The translation is integrated into a target TCP
position (:class:`~xembody.envs.control.TargetPoseTracker`, velocity feed-forward) and the native
``d = clip((p_command - p_tcp) / 0.05, -1, 1)`` is sent: a native unit moves the TCP less than
0.05 m in one 20 Hz step, so a one-to-one mapping would under-shoot every command.
Gripper: native ``2 * g - 1`` (Fetch: +1 opens, -1 closes). ``raw_action`` is the 4-D native
command exactly as sent.

Canonical base frame in the sim: origin at ``robot0:shoulder_pan_link`` (the arm's mount on the
torso), axes of ``robot0:base_link`` (x toward the table, z up).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Unpack

import gymnasium as gym
import numpy as np

from xembody.envs.base import EnvOptions, SimArmEnv, pose_matrix
from xembody.errors import ConfigError
from xembody.normalize.scaling import TRANSLATION_BOUND_M
from xembody.tasks import TaskSpec, fetch_tasks

#: Block rise (m) above its resting height that counts as lifted.
LIFT_HEIGHT = 0.04
#: Observation key -> Fetch camera (None: no camera, zeros are returned).
CAMERAS: dict[str, str | None] = {"image": "external_camera_0", "wrist_image": None}
#: The gripper camera of gymnasium-robotics' Fetch model, used as ``wrist_image`` only when asked
#: (``wrist_camera=True``); by default xembody's Fetch has no wrist camera.
GRIPPER_CAMERA = "gripper_camera_rgb"
#: Colour of the Lift block (robosuite's Lift cube is red; one instruction for every robot).
BLOCK_RGBA = (0.8, 0.1, 0.1, 1.0)


#: The tasks on Fetch: the task table's entries with a Fetch scene.
FETCH_TASKS: dict[str, TaskSpec] = fetch_tasks()


def fetch_env_id(task: str) -> str:
    """Gymnasium id of ``task`` on Fetch: ``xembody/<Task>-Fetch-v0``."""
    return f"xembody/{task}-Fetch-v0"


def register_fetch_envs() -> None:
    """Register ``xembody/Lift-Fetch-v0`` and ``xembody/Reach-Fetch-v0`` (idempotent)."""
    for task in FETCH_TASKS:
        gid = fetch_env_id(task)
        if gid in gym.registry:
            continue
        gym.register(
            id=gid,
            entry_point="xembody.envs.fetch:FetchEnv",
            kwargs={"task": task, "robot": "fetch"},
            max_episode_steps=None,
            disable_env_checker=True,
        )


@dataclass(frozen=True)
class FetchRobot:
    """The resolved robot: registry key and config (``simulator.backend == "gymnasium_robotics"``)."""

    name: str
    config: Any


def resolve_fetch_robot(robot: str, registry: str | None = None) -> FetchRobot:
    """The registry entry ``robot``; it must have the ``gymnasium_robotics`` backend."""
    from xembody.envs.robots import require_backend
    from xembody.robots.registry import load_registry

    config = load_registry(registry)[robot]
    require_backend(config, "gymnasium_robotics")
    return FetchRobot(robot, config)


class FetchEnv(SimArmEnv):
    """A Fetch task observed and commanded in the common spaces (see the module docstring)."""

    CAMERAS = CAMERAS
    raw_action_dim = 4

    def __init__(
        self,
        task: str = "Lift",
        robot: str = "fetch",
        *,
        registry: str | None = None,
        wrist_camera: bool = False,
        start: str = "native",
        **options: Unpack[EnvOptions],
    ) -> None:
        if start != "native":
            raise ConfigError(
                f"start: {start!r} is not available on Fetch (gymnasium-robotics resets its own "
                "arm; the canonical start is implemented for the robosuite arms); use "
                "start='native'"
            )
        #: how the arm is placed at reset (docs/conventions.md, "Task geometry")
        self.start = start

        if task not in FETCH_TASKS:
            from xembody.errors import closest

            raise ConfigError(
                f"task: expected one of {sorted(FETCH_TASKS)} on Fetch, found {task!r}"
                f"{closest(task, FETCH_TASKS)}"
            )
        self.task = FETCH_TASKS[task]
        self.robot = resolve_fetch_robot(robot, registry)
        names = dict(CAMERAS)
        if wrist_camera:
            names["wrist_image"] = GRIPPER_CAMERA
        self.has_wrist_camera = bool(wrist_camera)
        self._configure(names, **options)
        self.fetch_env = self._build()

        from xembody.sim import fetch_reference as ref

        m = self.model
        arm = [m.joint(j).id for j in ref.ARM_JOINTS]
        self._bind(
            qpos_index=np.array([m.jnt_qposadr[j] for j in arm]),
            qvel_index=np.array([m.jnt_dofadr[j] for j in arm]),
            gripper_qpos_index=np.array([m.jnt_qposadr[m.joint(j).id] for j in ref.GRIPPER_JOINTS]),
            frame_bodies=(m.body(ref.MOUNT_BODY).id, m.body(ref.ROBOT_BASE_BODY).id),
            grip_site=m.site(ref.GRIP_SITE).id,
            simulator="Fetch",
        )
        self._object = m.body("object0").id if self.task.fetch_scene == "FetchPickAndPlace" else -1
        if self.task.name == "Lift":
            m.site_rgba[m.site("target0").id, 3] = 0.0  # the pick-and-place goal is not used
            block = m.geom("object0").id
            m.geom_matid[block] = -1
            m.geom_rgba[block] = BLOCK_RGBA
        self._renderer: Any = None
        self._model_xml: str | None = None
        self._rest_z = 0.0
        self._define_spaces(7)

    # ---------------------------------------------------------------- construction
    def _build(self) -> Any:
        from xembody.sim.fetch_reference import build_fetch_env

        size = max(self.image_size, 128)
        env = build_fetch_env(str(self.task.fetch_scene), width=size, height=size)
        if self.render_quality == "fast":
            env.model.vis.quality.offsamples = 0
            env.model.light_castshadow[:] = 0
            env.model.mat_reflectance[:] = 0.0
        return env

    @property
    def model(self) -> Any:
        """The MuJoCo ``MjModel`` of the Fetch scene."""
        return self.fetch_env.model

    @property
    def data(self) -> Any:
        """The MuJoCo ``MjData`` of the Fetch scene."""
        return self.fetch_env.data

    def model_xml(self) -> str:
        """The scene's MJCF as one string (includes resolved, asset paths absolute), for replay."""
        if self._model_xml is None:
            import os
            import re

            import mujoco

            spec = mujoco.MjSpec.from_file(self.fetch_env.fullpath)
            spec.compile()
            base = os.path.dirname(self.fetch_env.fullpath)

            def absolute(match: re.Match[str]) -> str:
                path = os.path.normpath(os.path.join(base, match.group(2)))
                return f'{match.group(1)}="{path}/"'

            self._model_xml = re.sub(r'(meshdir|texturedir)="([^"]*)"', absolute, spec.to_xml())
        return self._model_xml

    # ---------------------------------------------------------------- the simulator
    def _object_poses_world(self) -> list[np.ndarray]:
        d = self.data
        if self._object >= 0:
            return [pose_matrix(d.xpos[self._object], d.xmat[self._object].reshape(3, 3))]
        return [pose_matrix(np.asarray(self.fetch_env.goal, dtype=np.float64), np.eye(3))]

    def _render_camera(self, camera: str) -> np.ndarray:
        import mujoco

        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.image_size, self.image_size)
        self._renderer.update_scene(self.data, camera=camera)
        return np.ascontiguousarray(self._renderer.render())

    def _success(self) -> bool:
        d = self.data
        if self.task.name == "Lift":
            return bool(d.xpos[self._object][2] > self._rest_z + LIFT_HEIGHT)
        dist = np.linalg.norm(d.site_xpos[self._site_id] - self.fetch_env.goal)
        return bool(dist < self.fetch_env.distance_threshold)

    def _reset_backend(self) -> None:
        self.fetch_env.reset(seed=int(self.np_random.integers(0, 2**31 - 1)))
        import mujoco

        mujoco.mj_kinematics(self.model, self.data)
        if self._object >= 0:
            self._rest_z = float(self.data.xpos[self._object][2])

    def command_for(self, action: np.ndarray) -> np.ndarray:
        """Update the target by ``action  # (7,)``; return the native 4-D Fetch command."""
        a = np.array(action, dtype=np.float64)
        a[3:6] = 0.0  # orientation is Fetch's own (held pointing down); masked in the data
        self.tracker.update(a, self._T_canonical_tcp)
        p_cmd = self.tracker.command_pose()[:3, 3]
        R_wc = self.T_world_canonical[:3, :3]
        d = R_wc @ (p_cmd - self._T_canonical_tcp[:3, 3]) / TRANSLATION_BOUND_M
        native = np.concatenate([np.clip(d, -1.0, 1.0), [2.0 * float(a[6]) - 1.0]])
        return native.astype(np.float32)

    def _step_backend(self, raw: np.ndarray) -> None:
        self.fetch_env.step(raw)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        env = getattr(self, "fetch_env", None)
        if env is not None:
            env.close()
            self.fetch_env = None


__all__ = [
    "CAMERAS",
    "FETCH_TASKS",
    "LIFT_HEIGHT",
    "FetchEnv",
    "fetch_env_id",
    "register_fetch_envs",
    "resolve_fetch_robot",
]
