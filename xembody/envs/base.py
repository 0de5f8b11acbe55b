"""``SimArmEnv``: what every simulated arm shares as a Gymnasium environment in the common spaces.

A backend (robosuite's arms: :class:`~xembody.envs.env.XEmbodyEnv`; gymnasium-robotics' Fetch:
:class:`~xembody.envs.fetch.FetchEnv`) holds only its simulator; this base holds the rest, so that
one state, one action decoding and one set of recorded fields serve every robot:

- **Spaces.** Action ``Box([-1]*6 + [0], [1]*7)`` (docs/conventions.md, "7-D common action");
  observation ``Dict`` of the camera images (uint8 ``(H, W, 3)``, upright), ``state  # (8,)``,
  ``joint_state  # (dof,)`` and ``object_state  # (7 * n_objects,)``, all float32.
- **State.** Assembled by :func:`xembody.normalize.state.state_from_poses` from the URDF FK of
  the arm joints and :func:`xembody.normalize.state.gripper_widths` of the gripper joints: the same
  functions, on the same joints, as the dataset's state.
- **Action.** A :class:`~xembody.envs.control.TargetPoseTracker` integrates the scaled action into
  a target TCP pose (rotation through :func:`xembody.normalize.actions.decode_rotation_delta`); the
  backend's :meth:`command_for` turns the target into its native command.
- **Bookkeeping.** Seeding (an env seed is used by the first reset), step count, success,
  truncation at ``horizon``, and the step ``info``: ``raw_action`` (the native command exactly as
  sent, float64), ``success``, ``joint_state``, ``gripper_qpos``, ``language_instruction``.
- **Lossless accessors** for what a recording keeps (float64 copies): :meth:`joint_state`,
  :meth:`joint_velocities`, :meth:`gripper_qpos`, :meth:`sim_state`, :meth:`model_xml`.

Every backend is a MuJoCo scene. A backend sets, in its ``__init__``: :meth:`_configure` (the
common arguments), :meth:`_bind` (its joint, frame and site indices) and :meth:`_define_spaces`;
and implements :attr:`model`, :attr:`data`, :meth:`model_xml`, :meth:`_reset_backend`,
:meth:`_step_backend`, :meth:`_success`, :meth:`_object_poses_world`, :meth:`command_for`, and
:meth:`_render_camera` (or :meth:`_images` when its simulator renders the frames itself).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar, TypedDict

import gymnasium as gym
import numpy as np

from xembody.envs.control import TargetPoseTracker
from xembody.envs.rendering import check_render_quality
from xembody.errors import ConfigError, EnvError, check_choice
from xembody.normalize.state import gripper_widths, state_from_poses
from xembody.robots.transforms import matrix_to_quat_xyzw

OBS_MODES: tuple[str, ...] = ("rgb", "lowdim")
ACTION_LOW = np.array([-1.0] * 6 + [0.0], dtype=np.float32)
ACTION_HIGH = np.ones(7, dtype=np.float32)


def pose_matrix(pos: np.ndarray, R: np.ndarray) -> np.ndarray:
    """``T  # (4, 4)`` float64 of a position ``(3,)`` and a rotation matrix ``(3, 3)``."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = pos
    return T


def rigid_inverse(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform ``T  # (4, 4)``: ``[R^T, -R^T p]``."""
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def pose_to_vec7(T: np.ndarray) -> np.ndarray:
    """``[x, y, z, qx, qy, qz, qw]  # (7,)`` of an object pose ``T  # (4, 4)`` (qw >= 0: objects
    rest near the identity orientation, where that rule is continuous)."""
    return np.concatenate([T[:3, 3], np.asarray(matrix_to_quat_xyzw(T[:3, :3]))])


class EnvOptions(TypedDict, total=False):
    """The keyword arguments every backend takes (defaults in brackets).

    ``image_size`` [128] square camera size in pixels (8 to 1024); ``cameras``
    [``("image", "wrist_image")``] observation images (rgb mode); ``obs_mode`` [``"rgb"``] or
    ``"lowdim"`` (no images); ``seed`` [None] seed of the first reset; ``render_quality``
    [``"fast"``] or ``"full"``; ``render_mode`` [None] or ``"rgb_array"``; ``horizon`` [the task's]
    steps before truncation.
    """

    image_size: int
    cameras: tuple[str, ...] | list[str]
    obs_mode: str
    seed: int | None
    render_quality: str
    render_mode: str | None
    horizon: int | None


class SimArmEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """One simulated arm and task, observed and commanded in the common spaces (module docstring).

    Attributes every backend has: ``task`` (its name, ``instruction``, ``horizon``), ``robot``
    (``name`` and registry ``config``), ``start``, ``obs_mode``, ``cameras``, ``camera_names``,
    ``recorded_cameras``, ``image_size``, ``render_mode``, ``horizon``, ``language_instruction``,
    ``dof``, ``tracker``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}  # noqa: RUF012 (gymnasium API)
    #: Observation image key -> the backend's camera (None: no such camera, the image is zeros).
    CAMERAS: ClassVar[Mapping[str, str | None]] = {}

    task: Any
    robot: Any
    start: str
    #: Width of the backend's native command (``info["raw_action"]``).
    raw_action_dim: int

    # ---------------------------------------------------------------- construction (backends)
    def _configure(
        self,
        camera_names: Mapping[str, str | None] | None = None,
        *,
        image_size: int = 128,
        cameras: tuple[str, ...] | list[str] = ("image", "wrist_image"),
        obs_mode: str = "rgb",
        seed: int | None = None,
        render_quality: str = "fast",
        render_mode: str | None = None,
        horizon: int | None = None,
    ) -> None:
        """Check and keep the :class:`EnvOptions` (``self.task`` is set first).

        ``camera_names``: observation image key -> camera, when it differs from :attr:`CAMERAS`.
        """
        check_choice("obs_mode", obs_mode, OBS_MODES)
        unknown = [c for c in cameras if c not in self.CAMERAS]
        if unknown:
            raise ConfigError(f"cameras: expected names from {list(self.CAMERAS)}, found {unknown}")
        if not (isinstance(image_size, int) and 8 <= image_size <= 1024):
            raise ConfigError(f"image_size: expected an int in [8, 1024], found {image_size!r}")
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode: expected None or 'rgb_array', found {render_mode!r}")
        self.render_quality = check_render_quality(render_quality)
        self.obs_mode = obs_mode
        self.cameras = tuple(cameras) if obs_mode == "rgb" else ()
        self.camera_names: dict[str, str | None] = dict(camera_names or self.CAMERAS)
        #: the observation images that come from a camera (what a recording keeps)
        self.recorded_cameras = tuple(c for c in self.cameras if self.camera_names[c] is not None)
        self.image_size = image_size
        self.render_mode = render_mode
        self.horizon = int(horizon if horizon is not None else self.task.horizon)
        self.language_instruction: str = self.task.instruction
        self._seed = seed
        # no workspace clamp: the registry's workspace boxes are conservative summaries and
        # exclude task regions the arms do reach (e.g. xarm7 x <= 0.46 m, the cube sits at 0.56 m)
        self.tracker = TargetPoseTracker()
        self._step = 0
        self._T_canonical_tcp = np.eye(4)
        self._kin: Any = None

    def _bind(
        self,
        *,
        qpos_index: np.ndarray,
        qvel_index: np.ndarray,
        gripper_qpos_index: np.ndarray,
        frame_bodies: tuple[int, int],
        grip_site: int,
        simulator: str,
    ) -> None:
        """Indices into the MuJoCo state, and the URDF kinematics of the registry entry.

        ``frame_bodies = (origin body, axes body)`` of the canonical base frame; ``grip_site``:
        the simulator's grip site; ``simulator`` names it in errors.
        """
        self._qpos_idx = np.asarray(qpos_index)
        self._qvel_idx = np.asarray(qvel_index)
        self._gripper_qpos_idx = np.asarray(gripper_qpos_index)
        self._frame_bodies = frame_bodies
        self._site_id = int(grip_site)
        self.dof = len(self._qpos_idx)
        if self.robot.config is not None:
            from xembody.robots.kinematics import kinematics_for

            self._kin = kinematics_for(self.robot.config)
            if self._kin.dof != self.dof:
                raise EnvError(
                    f"robot {self.robot.name!r}: registry joint_names has {self._kin.dof} "
                    f"joints, {simulator} has {self.dof}"
                )

    def _define_spaces(self, object_state_dim: int) -> None:
        size = (self.image_size, self.image_size, 3)
        spaces: dict[str, gym.Space[Any]] = {
            key: gym.spaces.Box(0, 255, size, np.uint8) for key in self.cameras
        }
        spaces["state"] = gym.spaces.Box(-np.inf, np.inf, (8,), np.float32)
        spaces["joint_state"] = gym.spaces.Box(-np.inf, np.inf, (self.dof,), np.float32)
        spaces["object_state"] = gym.spaces.Box(-np.inf, np.inf, (object_state_dim,), np.float32)
        self.observation_space = gym.spaces.Dict(spaces)  # type: ignore[assignment]
        self.action_space = gym.spaces.Box(ACTION_LOW, ACTION_HIGH, dtype=np.float32)

    # ---------------------------------------------------------------- backend hooks
    @property
    def model(self) -> Any:
        """The MuJoCo ``MjModel`` of the scene."""
        raise NotImplementedError

    @property
    def data(self) -> Any:
        """The MuJoCo ``MjData`` of the scene."""
        raise NotImplementedError

    def model_xml(self) -> str:
        """The scene's MJCF as one string, for replay."""
        raise NotImplementedError

    def command_for(self, action: np.ndarray) -> np.ndarray:
        """Update the target by the clipped ``action  # (7,)``; return the native command."""
        raise NotImplementedError

    def _reset_backend(self) -> Any:
        """Reset the simulator (``self.np_random`` is seeded); return what :meth:`_images` reads."""
        raise NotImplementedError

    def _step_backend(self, raw: np.ndarray) -> Any:
        """Send the native command ``raw``; return what :meth:`_images` reads."""
        raise NotImplementedError

    def _success(self) -> bool:
        raise NotImplementedError

    def _object_poses_world(self) -> list[np.ndarray]:
        """World poses ``(4, 4)`` of the task's objects, in ``object_state`` order."""
        raise NotImplementedError

    def _render_camera(self, camera: str) -> np.ndarray:
        """One upright uint8 frame ``(H, W, 3)`` of ``camera``."""
        raise NotImplementedError

    def _images(self, backend_obs: Any) -> dict[str, np.ndarray]:
        """The observation images, in ``self.cameras`` order (zeros for a missing camera)."""
        out: dict[str, np.ndarray] = {}
        for key in self.cameras:
            camera = self.camera_names[key]
            if camera is None:
                out[key] = np.zeros((self.image_size, self.image_size, 3), np.uint8)
            else:
                out[key] = self._render_camera(camera)
        return out

    # ---------------------------------------------------------------- frames and accessors
    @property
    def T_world_canonical(self) -> np.ndarray:
        """Pose of the canonical base frame in the simulator world, (4, 4)."""
        d = self.data
        origin, axes = self._frame_bodies
        return pose_matrix(d.xpos[origin], d.xmat[axes].reshape(3, 3))

    def sim_T_canonical_site(self) -> np.ndarray:
        """The simulator's own grip-site pose in the canonical frame, (4, 4)."""
        d = self.data
        T_ws = pose_matrix(d.site_xpos[self._site_id], d.site_xmat[self._site_id].reshape(3, 3))
        return rigid_inverse(self.T_world_canonical) @ T_ws

    def fk_T_canonical_tcp(self, q: np.ndarray | None = None) -> np.ndarray:
        """TCP pose ``(4, 4)`` in the canonical frame by URDF FK (simulator site if no config)."""
        if self._kin is None:
            return self.sim_T_canonical_site()
        return np.asarray(self._kin.fk(self.joint_state() if q is None else q))

    def joint_state(self) -> np.ndarray:
        """Arm joint positions ``(dof,)`` float64 (registry ``joint_names`` order)."""
        return np.array(self.data.qpos[self._qpos_idx], dtype=np.float64)

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)  # (dof,) each``: the arm joints' ranges (the registry URDF's; without a
        registry entry unknown, so unbounded)."""
        if self._kin is None:
            return np.full(self.dof, -np.inf), np.full(self.dof, np.inf)
        return np.asarray(self._kin.lower), np.asarray(self._kin.upper)

    def joint_velocities(self) -> np.ndarray:
        """Arm joint velocities ``(dof,)`` float64 (registry ``joint_names`` order)."""
        return np.array(self.data.qvel[self._qvel_idx], dtype=np.float64)

    def gripper_qpos(self) -> np.ndarray:
        """Native gripper joint positions ``(G,)`` float64 (registry ``gripper.joint_names`` order)."""
        return np.array(self.data.qpos[self._gripper_qpos_idx], dtype=np.float64)

    def sim_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The whole MuJoCo state ``(qpos (nq,), qvel (nv,))`` float64 copies, for replay."""
        d = self.data
        return np.array(d.qpos, dtype=np.float64), np.array(d.qvel, dtype=np.float64)

    def gripper_width(self) -> float:
        """Finger gap in metres, by :func:`xembody.normalize.state.gripper_widths` (0 without config)."""
        if self.robot.config is None:
            return 0.0
        return float(gripper_widths(self.robot.config, self.gripper_qpos()[None], (1,))[0])

    # ---------------------------------------------------------------- observations
    def _object_state(self) -> np.ndarray:
        T_cw = rigid_inverse(self.T_world_canonical)
        poses = [pose_to_vec7(T_cw @ T_wo) for T_wo in self._object_poses_world()]
        return np.concatenate(poses).astype(np.float32)

    def _observe(self, backend_obs: Any) -> dict[str, np.ndarray]:
        # body / site poses after mj_step lag qpos by one substep; recompute them from qpos so that
        # object_state and the simulator's grip site match joint_state exactly
        import mujoco

        mujoco.mj_kinematics(self.model, self.data)
        q = self.joint_state()
        T = self.fk_T_canonical_tcp(q)
        self._T_canonical_tcp = T
        obs = self._images(backend_obs)
        obs["state"] = state_from_poses(T[None], np.array([self.gripper_width()]))[0]
        obs["joint_state"] = q.astype(np.float32)
        obs["object_state"] = self._object_state()
        return obs

    def _info(self, raw: np.ndarray, success: bool) -> dict[str, Any]:
        return {
            # the command exactly as sent to the simulator (float64)
            "raw_action": np.asarray(raw, dtype=np.float64),
            "success": success,
            "joint_state": self.joint_state().astype(np.float32),
            "gripper_qpos": self.gripper_qpos().astype(np.float32),
            "language_instruction": self.language_instruction,
        }

    # ---------------------------------------------------------------- gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        if seed is None and self._seed is not None:
            seed, self._seed = self._seed, None
        super().reset(seed=seed)
        backend_obs = self._reset_backend()
        self._step = 0
        self.tracker.reset(self.fk_T_canonical_tcp())
        obs = self._observe(backend_obs)
        return obs, self._info(np.zeros(self.raw_action_dim), False)

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float32)
        if a.shape != (7,):
            raise ConfigError(f"action: expected shape (7,), found {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ConfigError(f"action: expected finite numbers, found {a.tolist()}")
        raw = self.command_for(np.clip(a, ACTION_LOW, ACTION_HIGH))
        backend_obs = self._step_backend(raw)
        self._step += 1
        success = self._success()
        obs = self._observe(backend_obs)
        truncated = self._step >= self.horizon and not success
        return obs, float(success), success, truncated, self._info(raw, success)

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode != "rgb_array":
            return None
        return self._render_camera(str(self.camera_names["image"]))


__all__ = [
    "ACTION_HIGH",
    "ACTION_LOW",
    "OBS_MODES",
    "EnvOptions",
    "SimArmEnv",
    "pose_matrix",
    "pose_to_vec7",
    "rigid_inverse",
]
