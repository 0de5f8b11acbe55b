"""``FetchEnv``: gymnasium-robotics' Fetch arm (embodiment ``fetch``) in the common spaces.

A second simulator beside robosuite. The gymnasium-robotics environment is ``self.fetch_env``
(composition; built by :func:`xembody.robots.fetch_reference.build_fetch_env`: 20 Hz, torso at its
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
``d = clip((p_command - p_tcp) / 0.05, -1, 1)`` is sent: a native unit moves the TCP only about
70 % of 0.05 m in one 20 Hz step, so a one-to-one mapping would under-shoot every command.
Gripper: native ``2 * g - 1`` (Fetch: +1 opens, -1 closes). ``raw_action`` is the 4-D native
command exactly as sent.

Canonical base frame in the sim: origin at ``robot0:shoulder_pan_link`` (the arm's mount on the
torso), axes of ``robot0:base_link`` (x toward the table, z up).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from xembody.envs.control import TRANSLATION_BOUND_M, TargetPoseTracker
from xembody.envs.tasks import TASKS
from xembody.errors import EnvError, UnknownEmbodimentError, UsageError
from xembody.normalize.state import gripper_widths, state_from_poses
from xembody.robots.transforms import matrix_to_quat_xyzw

#: Block rise (m) above its resting height that counts as lifted.
LIFT_HEIGHT = 0.04
#: Observation key -> Fetch camera (None: no camera, zeros are returned).
CAMERAS: dict[str, str | None] = {"image": "external_camera_0", "wrist_image": None}
#: The gripper camera of gymnasium-robotics' Fetch model, used as ``wrist_image`` only when asked
#: (``wrist_camera=True``); by default xembody's Fetch has no wrist camera.
GRIPPER_CAMERA = "gripper_camera_rgb"
#: Colour of the Lift block (robosuite's Lift cube is red; one instruction for every robot).
BLOCK_RGBA = (0.8, 0.1, 0.1, 1.0)
OBS_MODES: tuple[str, ...] = ("rgb", "lowdim")
_ACTION_LOW = np.array([-1.0] * 6 + [0.0], dtype=np.float32)
_ACTION_HIGH = np.ones(7, dtype=np.float32)


@dataclass(frozen=True)
class FetchTask:
    """One task on Fetch: gymnasium-robotics scene, instruction, horizon (steps), tracked object."""

    name: str
    scene: str
    instruction: str
    horizon: int
    object_name: str


FETCH_TASKS: dict[str, FetchTask] = {
    "Lift": FetchTask(
        "Lift", "FetchPickAndPlace", TASKS["Lift"].instruction, TASKS["Lift"].horizon, "cube"
    ),
    "Reach": FetchTask("Reach", "FetchReach", "move the gripper to the red target", 50, "target"),
}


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


def _pose(pos: np.ndarray, R: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = pos
    return T


def _vec7(T: np.ndarray) -> np.ndarray:
    return np.concatenate([T[:3, 3], np.asarray(matrix_to_quat_xyzw(T[:3, :3]))])


@dataclass(frozen=True)
class FetchRobot:
    """The resolved robot: registry key and config (``simulator.backend == "gymnasium_robotics"``)."""

    name: str
    config: Any


def resolve_fetch_robot(robot: str, registry: str | None = None) -> FetchRobot:
    """The registry entry ``robot``; it must have the ``gymnasium_robotics`` backend."""
    from xembody.robots.registry import load_registry

    config = load_registry(registry)[robot]
    sim = config.simulator
    if sim is None or sim.backend != "gymnasium_robotics":
        found = "no simulator" if sim is None else f"backend {sim.backend!r}"
        raise UnknownEmbodimentError(
            f"robot {robot!r}: registry field 'simulator.backend' must be 'gymnasium_robotics' "
            f"for a Fetch environment, found {found}"
        )
    return FetchRobot(robot, config)


class FetchEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """A Fetch task observed and commanded in the common spaces (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}  # noqa: RUF012 (gymnasium API)

    def __init__(
        self,
        task: str = "Lift",
        robot: str = "fetch",
        *,
        image_size: int = 128,
        cameras: tuple[str, ...] | list[str] = ("image", "wrist_image"),
        obs_mode: str = "rgb",
        seed: int | None = None,
        render_mode: str | None = None,
        horizon: int | None = None,
        registry: str | None = None,
        render_quality: str = "fast",
        wrist_camera: bool = False,
        start: str = "native",
    ) -> None:
        from xembody.envs.rendering import check_render_quality

        if start != "native":
            raise UsageError(
                f"start: {start!r} is not available on Fetch (gymnasium-robotics resets its own "
                "arm; the canonical start is implemented for the robosuite arms); use "
                "start='native'"
            )
        #: how the arm is placed at reset (docs/conventions.md, "Task geometry")
        self.start = start

        if task not in FETCH_TASKS:
            from xembody.errors import closest

            raise UsageError(
                f"task: expected one of {sorted(FETCH_TASKS)} on Fetch, found {task!r}"
                f"{closest(task, FETCH_TASKS)}"
            )
        self.task = FETCH_TASKS[task]
        self.robot = resolve_fetch_robot(robot, registry)
        if obs_mode not in OBS_MODES:
            raise UsageError(f"obs_mode: expected one of {list(OBS_MODES)}, found {obs_mode!r}")
        unknown = [c for c in cameras if c not in CAMERAS]
        if unknown:
            raise UsageError(f"cameras: expected names from {list(CAMERAS)}, found {unknown}")
        if not (isinstance(image_size, int) and 8 <= image_size <= 1024):
            raise UsageError(f"image_size: expected an int in [8, 1024], found {image_size!r}")
        if render_mode not in (None, "rgb_array"):
            raise UsageError(f"render_mode: expected None or 'rgb_array', found {render_mode!r}")
        self.render_quality = check_render_quality(render_quality)
        self.obs_mode = obs_mode
        self.cameras = tuple(cameras) if obs_mode == "rgb" else ()
        self.camera_names = dict(CAMERAS)
        if wrist_camera:
            self.camera_names["wrist_image"] = GRIPPER_CAMERA
        self.has_wrist_camera = bool(wrist_camera)
        #: the observation images that come from a camera (what a recording keeps)
        self.recorded_cameras = tuple(c for c in self.cameras if self.camera_names[c] is not None)
        self.image_size = image_size
        self.render_mode = render_mode
        self.horizon = int(horizon if horizon is not None else self.task.horizon)
        self.language_instruction = self.task.instruction
        self.fetch_env = self._build()
        self._seed = seed

        from xembody.robots import fetch_reference as ref
        from xembody.robots.kinematics import kinematics_for

        m = self.model
        self._kin = kinematics_for(self.robot.config)
        arm = [m.joint(j).id for j in ref.ARM_JOINTS]
        self.dof = len(arm)
        self._qpos_idx = np.array([m.jnt_qposadr[j] for j in arm])
        self._qvel_idx = np.array([m.jnt_dofadr[j] for j in arm])
        self._gripper_qpos_idx = np.array(
            [m.jnt_qposadr[m.joint(j).id] for j in ref.GRIPPER_JOINTS]
        )
        self._mount = m.body(ref.MOUNT_BODY).id
        self._base = m.body(ref.ROBOT_BASE_BODY).id
        self._site = m.site(ref.GRIP_SITE).id
        self._object = m.body("object0").id if self.task.scene == "FetchPickAndPlace" else -1
        if self.task.name == "Lift":
            m.site_rgba[m.site("target0").id, 3] = 0.0  # the pick-and-place goal is not used
            block = m.geom("object0").id
            m.geom_matid[block] = -1
            m.geom_rgba[block] = BLOCK_RGBA
        if self._kin.dof != self.dof:
            raise EnvError(
                f"robot {self.robot.name!r}: registry joint_names has {self._kin.dof} joints, "
                f"Fetch has {self.dof}"
            )
        self.tracker = TargetPoseTracker()
        self._renderer: Any = None
        self._model_xml: str | None = None
        self._step = 0
        self._rest_z = 0.0
        self._T_canonical_tcp = np.eye(4)

        size = (image_size, image_size, 3)
        spaces: dict[str, gym.Space[Any]] = {
            key: gym.spaces.Box(0, 255, size, np.uint8) for key in self.cameras
        }
        spaces["state"] = gym.spaces.Box(-np.inf, np.inf, (8,), np.float32)
        spaces["joint_state"] = gym.spaces.Box(-np.inf, np.inf, (self.dof,), np.float32)
        spaces["object_state"] = gym.spaces.Box(-np.inf, np.inf, (7,), np.float32)
        self.observation_space = gym.spaces.Dict(spaces)  # type: ignore[assignment]
        self.action_space = gym.spaces.Box(_ACTION_LOW, _ACTION_HIGH, dtype=np.float32)

    # ---------------------------------------------------------------- construction
    def _build(self) -> Any:
        from xembody.robots.fetch_reference import build_fetch_env

        size = max(self.image_size, 128)
        env = build_fetch_env(self.task.scene, width=size, height=size)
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

    # ---------------------------------------------------------------- frames
    @property
    def T_world_canonical(self) -> np.ndarray:
        """Pose of the canonical base frame in the MuJoCo world, (4, 4)."""
        d = self.data
        return _pose(d.xpos[self._mount].copy(), d.xmat[self._base].reshape(3, 3).copy())

    def sim_T_canonical_site(self) -> np.ndarray:
        """The simulator's own grip-site pose (``robot0:grip``) in the canonical frame, (4, 4)."""
        d = self.data
        T_ws = _pose(d.site_xpos[self._site].copy(), d.site_xmat[self._site].reshape(3, 3).copy())
        return np.linalg.inv(self.T_world_canonical) @ T_ws

    def joint_state(self) -> np.ndarray:
        """Arm joint positions ``(7,)`` float64, registry order."""
        return np.array(self.data.qpos[self._qpos_idx], dtype=np.float64)

    def joint_velocities(self) -> np.ndarray:
        """Arm joint velocities ``(7,)`` float64, registry order."""
        return np.array(self.data.qvel[self._qvel_idx], dtype=np.float64)

    def fk_T_canonical_tcp(self, q: np.ndarray | None = None) -> np.ndarray:
        """TCP pose ``(4, 4)`` in the canonical frame by URDF forward kinematics."""
        return np.asarray(self._kin.fk(self.joint_state() if q is None else q))

    def gripper_qpos(self) -> np.ndarray:
        """Native gripper joint positions ``(2,)`` float64 (registry ``gripper.joint_names`` order)."""
        return np.array(self.data.qpos[self._gripper_qpos_idx], dtype=np.float64)

    def sim_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The whole MuJoCo state ``(qpos (nq,), qvel (nv,))`` float64 copies, for replay."""
        return np.array(self.data.qpos, dtype=np.float64), np.array(
            self.data.qvel, dtype=np.float64
        )

    def gripper_width(self) -> float:
        """Finger gap in metres, by :func:`xembody.normalize.state.gripper_widths`."""
        return float(gripper_widths(self.robot.config, self.gripper_qpos()[None], (1,))[0])

    # ---------------------------------------------------------------- observations
    def _object_pose_world(self) -> np.ndarray:
        d = self.data
        if self._object >= 0:
            return _pose(d.xpos[self._object].copy(), d.xmat[self._object].reshape(3, 3).copy())
        return _pose(np.asarray(self.fetch_env.goal, dtype=np.float64), np.eye(3))

    def _render(self, camera: str) -> np.ndarray:
        import mujoco

        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.image_size, self.image_size)
        self._renderer.update_scene(self.data, camera=camera)
        return np.ascontiguousarray(self._renderer.render())

    def _observe(self) -> dict[str, np.ndarray]:
        import mujoco

        # poses after mj_step lag qpos by one substep: recompute them from qpos
        mujoco.mj_kinematics(self.model, self.data)
        q = self.joint_state()
        T = self.fk_T_canonical_tcp(q)
        self._T_canonical_tcp = T
        obs: dict[str, np.ndarray] = {}
        for key in self.cameras:
            cam = self.camera_names[key]
            if cam is None:
                obs[key] = np.zeros((self.image_size, self.image_size, 3), np.uint8)
            else:
                obs[key] = self._render(cam)
        obs["state"] = state_from_poses(T[None], np.array([self.gripper_width()]))[0]
        obs["joint_state"] = q.astype(np.float32)
        T_co = np.linalg.inv(self.T_world_canonical) @ self._object_pose_world()
        obs["object_state"] = _vec7(T_co).astype(np.float32)
        return obs

    def _success(self) -> bool:
        d = self.data
        if self.task.name == "Lift":
            return bool(d.xpos[self._object][2] > self._rest_z + LIFT_HEIGHT)
        dist = np.linalg.norm(d.site_xpos[self._site] - self.fetch_env.goal)
        return bool(dist < self.fetch_env.distance_threshold)

    # ---------------------------------------------------------------- gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        if seed is None and self._seed is not None:
            seed, self._seed = self._seed, None
        super().reset(seed=seed)
        self.fetch_env.reset(seed=int(self.np_random.integers(0, 2**31 - 1)))
        import mujoco

        mujoco.mj_kinematics(self.model, self.data)
        if self._object >= 0:
            self._rest_z = float(self.data.xpos[self._object][2])
        self._step = 0
        self.tracker.reset(self.fk_T_canonical_tcp())
        obs = self._observe()
        return obs, self._info(np.zeros(4), False)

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

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float32)
        if a.shape != (7,):
            raise UsageError(f"action: expected shape (7,), found {a.shape}")
        if not np.all(np.isfinite(a)):
            raise UsageError(f"action: expected finite numbers, found {a.tolist()}")
        a = np.clip(a, _ACTION_LOW, _ACTION_HIGH)
        raw = self.command_for(a)
        self.fetch_env.step(raw)
        self._step += 1
        success = self._success()
        obs = self._observe()
        truncated = self._step >= self.horizon and not success
        return obs, float(success), success, truncated, self._info(raw, success)

    def _info(self, raw: np.ndarray, success: bool) -> dict[str, Any]:
        return {
            "raw_action": np.asarray(raw, dtype=np.float64),  # exactly as sent
            "success": success,
            "joint_state": self.joint_state().astype(np.float32),
            "gripper_qpos": self.gripper_qpos().astype(np.float32),
            "language_instruction": self.language_instruction,
        }

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode != "rgb_array":
            return None
        return self._render(str(self.camera_names["image"]))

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
    "FetchTask",
    "fetch_env_id",
    "register_fetch_envs",
    "resolve_fetch_robot",
]
