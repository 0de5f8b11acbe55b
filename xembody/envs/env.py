"""``XEmbodyEnv``: one robosuite arm and task as a Gymnasium environment in the common spaces.

Observation (``Dict``):

- ``image``, ``wrist_image``: uint8 ``(H, W, 3)``, upright (row 0 is the top); rgb mode only;
- ``state``  # (8,) float32: ``[x, y, z, qx, qy, qz, qw, gripper_width]``, the TCP pose in the
  canonical base frame by URDF forward kinematics of ``joint_state`` (DESIGN.md) and the finger
  opening in metres;
- ``joint_state``  # (dof,) float32: the simulator's arm joint positions (native order);
- ``object_state``  # (7 * n_objects,) float32: each task object's position and xyzw quaternion in
  the canonical base frame.

Action: ``Box([-1]*6 + [0], [1]*7)``, the scaled common action of DESIGN.md (0.05 m, 0.5 rad per
unit; gripper 1 = open, 0 = closed). A :class:`~xembody.envs.control.TargetPoseTracker` integrates
it into a target TCP pose, sent to robosuite's OSC as an absolute world-frame goal for its grip site
(``raw_action = [site position (3), site rotation vector (3), gripper command (+1 close)]``).

The canonical base frame in the simulator is the pose of the robot's base body ``robot0_base``
(the mount: z up, x towards the table, identical placement for every built-in arm).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from xembody.envs.control import (
    TargetPoseTracker,
    gripper_to_robosuite,
    matrix_to_rotvec,
)
from xembody.envs.rendering import apply_fast_rendering, check_render_quality
from xembody.envs.robots import SimRobot, resolve_robot
from xembody.envs.tasks import TaskSpec, get_task
from xembody.errors import EnvError, UsageError
from xembody.robots.transforms import matrix_to_quat_xyzw

#: Observation key -> robosuite camera name.
CAMERAS: dict[str, str] = {"image": "agentview", "wrist_image": "robot0_eye_in_hand"}
OBS_MODES: tuple[str, ...] = ("rgb", "lowdim")
_ACTION_LOW = np.array([-1.0] * 6 + [0.0], dtype=np.float32)
_ACTION_HIGH = np.ones(7, dtype=np.float32)
#: OSC stiffness for target tracking (see ``xembody robots calibrate``): stiff in position (small
#: tracking lag), softer in orientation (stiff orientation gains saturate the 9 N m wrists of
#: Sawyer and push the TCP centimetres off its path).
DEFAULT_KP: tuple[float, ...] = (1000.0, 1000.0, 1000.0, 200.0, 200.0, 200.0)
DEFAULT_DAMPING = 1.0


def _pose(pos: np.ndarray, R: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = pos
    return T


def _inv(T: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def pose_to_vec7(T: np.ndarray) -> np.ndarray:
    """``[x, y, z, qx, qy, qz, qw]  # (7,)`` of ``T  # (4, 4)`` (qw >= 0)."""
    return np.concatenate([T[:3, 3], np.asarray(matrix_to_quat_xyzw(T[:3, :3]))])


#: robosuite grippers integrate the +-1 command at ``speed`` per step; all but the Jaco hand use
#: 0.2 (closed in ~10 steps). Slower ones are raised to this so one gripper command acts alike.
GRIPPER_SPEED = 0.2


#: Seed of robosuite's model construction (scene randomization drawn once per env).
MODEL_SEED = 0


def _normalize_gripper_speed(gripper: Any) -> None:
    """Raise a robosuite gripper's per-step speed to :data:`GRIPPER_SPEED` (Jaco: 0.01)."""
    cls = type(gripper)
    speed = getattr(gripper, "speed", GRIPPER_SPEED)
    if isinstance(speed, (int, float)) and speed < GRIPPER_SPEED:
        gripper.__class__ = type(cls.__name__, (cls,), {"speed": property(lambda _: GRIPPER_SPEED)})


class XEmbodyEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """A robosuite task on one robot, observed and commanded in the common spaces.

    The robosuite environment is ``self.rs_env`` (composition). See the module docstring.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}  # noqa: RUF012 (gymnasium API)

    def __init__(
        self,
        task: str = "Lift",
        robot: str = "panda",
        *,
        image_size: int = 128,
        cameras: tuple[str, ...] | list[str] = ("image", "wrist_image"),
        obs_mode: str = "rgb",
        seed: int | None = None,
        render_quality: str = "fast",
        render_mode: str | None = None,
        horizon: int | None = None,
        registry: str | None = None,
        kp: float | Sequence[float] = DEFAULT_KP,
        damping_ratio: float = DEFAULT_DAMPING,
    ) -> None:
        self.task: TaskSpec = get_task(task)
        self.robot: SimRobot = resolve_robot(robot, registry)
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
        self.image_size = image_size
        self.render_mode = render_mode
        self.horizon = int(horizon if horizon is not None else self.task.horizon)
        self.language_instruction = self.task.instruction
        self.rs_env = self._build(kp, damping_ratio)
        # robosuite's ``sim.model.get_xml()`` is MuJoCo's mj_saveLastXML: the model parsed *last in
        # the process*, which is another env's once a second one is built. Take it now, while it
        # is still this env's.
        self._model_xml: str = self.rs_env.sim.model.get_xml()
        rob = self.rs_env.robots[0]
        self._rob = rob
        self.dof = len(rob.joint_indexes)
        self._qpos_idx = np.array(rob._ref_joint_pos_indexes)
        gripper = rob.gripper["right"]
        _normalize_gripper_speed(gripper)
        self._gripper_dof = int(gripper.dof)
        self._gripper_qpos_idx = np.array(rob._ref_gripper_joint_pos_indexes["right"])
        self._site_id = int(rob.eef_site_id["right"])
        self._gripper_map = self._gripper_width_map()
        self._kin = None
        if self.robot.config is not None:
            from xembody.robots.kinematics import kinematics_for

            self._kin = kinematics_for(self.robot.config)
            if self._kin.dof != self.dof:
                raise EnvError(
                    f"robot {self.robot.name!r}: registry joint_names has {self._kin.dof} joints, "
                    f"robosuite {self.robot.robosuite_robot} has {self.dof}"
                )
        # no workspace clamp: the registry's workspace boxes are conservative summaries and
        # exclude task regions the arms do reach (e.g. xarm7 x <= 0.46 m, the cube sits at 0.56 m)
        self.tracker = TargetPoseTracker()
        self.T_site_tcp = np.eye(4)
        self._step = 0
        self._T_canonical_tcp = np.eye(4)

        size = (image_size, image_size, 3)
        spaces: dict[str, gym.Space[Any]] = {
            key: gym.spaces.Box(0, 255, size, np.uint8) for key in self.cameras
        }
        spaces["state"] = gym.spaces.Box(-np.inf, np.inf, (8,), np.float32)
        spaces["joint_state"] = gym.spaces.Box(-np.inf, np.inf, (self.dof,), np.float32)
        spaces["object_state"] = gym.spaces.Box(
            -np.inf, np.inf, (self.task.object_state_dim,), np.float32
        )
        self.observation_space = gym.spaces.Dict(spaces)  # type: ignore[assignment]
        self.action_space = gym.spaces.Box(_ACTION_LOW, _ACTION_HIGH, dtype=np.float32)
        self._seed = seed

    # ---------------------------------------------------------------- construction
    def _build(self, kp: float | Sequence[float], damping_ratio: float) -> Any:
        from xembody._runtime import import_robosuite

        rs = import_robosuite()
        from robosuite.controllers import load_composite_controller_config

        ctrl = load_composite_controller_config(
            controller="BASIC", robot=self.robot.robosuite_robot
        )
        parts = ctrl["body_parts"]
        arm = parts["right"] if "right" in parts else parts["arms"]["right"]
        arm.update(
            type="OSC_POSE",
            input_type="absolute",
            input_ref_frame="world",
            kp=list(kp) if isinstance(kp, Sequence) else float(kp),
            damping_ratio=damping_ratio,
            interpolation=None,
            uncouple_pos_ori=False,  # decoupled OSC rings on Kinova3 / Jaco / IIWA
        )
        rgb = self.obs_mode == "rgb" and bool(self.cameras)
        offscreen = rgb or self.render_mode == "rgb_array"
        cams = [CAMERAS[c] for c in self.cameras] or ["agentview"]
        kwargs: dict[str, Any] = dict(self.task.robosuite_kwargs)
        try:
            env = rs.make(
                self.task.robosuite_env,
                robots=self.robot.robosuite_robot,
                gripper_types=self.robot.robosuite_gripper,
                controller_configs=ctrl,
                has_renderer=False,
                has_offscreen_renderer=offscreen,
                use_camera_obs=rgb,
                use_object_obs=True,
                camera_names=cams,
                camera_heights=self.image_size,
                camera_widths=self.image_size,
                reward_shaping=False,
                control_freq=20,
                horizon=10**9,
                ignore_done=True,
                hard_reset=False,
                # what robosuite randomizes while building the model (Lift's cube size, drawn
                # once per env) must not come from OS entropy: every env of a task and robot is
                # the same scene, so an episode replays from its seed in any process. Episodes
                # re-seed robosuite's generators from the episode seed at reset.
                seed=MODEL_SEED,
                **kwargs,
            )
        except Exception as exc:  # robosuite raises plain exceptions for bad names
            raise EnvError(
                f"could not build robosuite {self.task.robosuite_env} with robot "
                f"{self.robot.robosuite_robot!r} and gripper {self.robot.robosuite_gripper!r}: {exc}"
            ) from exc
        if self.render_quality == "fast":
            apply_fast_rendering(env)
        return env

    def _replace_objects(self) -> None:
        """Re-place the task's constrained object inside its reachable region (seeded)."""
        if self.task.placement is None:
            return
        name, (x0, x1), (y0, y1) = self.task.placement
        env = self.rs_env
        obj = next(o for o in env.objects if o.name == name)
        sim = env.sim
        adr = sim.model.get_joint_qpos_addr(obj.joints[0])[0]
        sim.data.qpos[adr] = self.np_random.uniform(x0, x1)
        sim.data.qpos[adr + 1] = self.np_random.uniform(y0, y1)
        sim.data.qvel[sim.model.get_joint_qvel_addr(obj.joints[0])[0] :][:6] = 0.0
        sim.forward()

    def _gripper_width_map(self) -> tuple[int, float, float, float, float]:
        """(sim qpos index, qpos_closed, qpos_open, width_closed, width_open) for the opening."""
        rob = self._rob
        joints = list(rob.gripper["right"].joints)
        cfg = self.robot.config
        if cfg is not None and cfg.gripper.joint_names and cfg.gripper.type == "parallel":
            want = cfg.gripper.joint_names[0]
            match = [
                j for j in joints if j == want or j == f"{rob.gripper['right'].naming_prefix}{want}"
            ]
            match = match or [j for j in joints if j.endswith(f"_{want}")]
            if not match:
                raise EnvError(
                    f"robot {cfg.name!r}: registry field 'gripper.joint_names[0]' = {want!r} is "
                    f"not a joint of the simulated gripper (joints {joints})"
                )
            idx = self.rs_env.sim.model.get_joint_qpos_addr(match[0])
            g = cfg.gripper
            return int(idx), g.qpos_closed, g.qpos_open, g.width_range[0], g.width_range[1]
        idx = self.rs_env.sim.model.get_joint_qpos_addr(joints[0])
        return int(idx), 0.0, 0.0, 0.0, 0.0

    # ---------------------------------------------------------------- frames
    @property
    def T_world_canonical(self) -> np.ndarray:
        """Pose of the canonical base frame (robot base body) in the simulator world, (4, 4)."""
        sim = self.rs_env.sim
        bid = sim.model.body_name2id(self._rob.robot_model.root_body)
        return _pose(sim.data.body_xpos[bid], sim.data.body_xmat[bid].reshape(3, 3))

    def sim_T_canonical_site(self) -> np.ndarray:
        """The simulator's own grip-site pose in the canonical frame, (4, 4)."""
        d = self.rs_env.sim.data
        T_ws = _pose(d.site_xpos[self._site_id], d.site_xmat[self._site_id].reshape(3, 3))
        return _inv(self.T_world_canonical) @ T_ws

    def model_xml(self) -> str:
        """This scene's MJCF as one string (as MuJoCo parsed it at construction), for replay."""
        return self._model_xml

    def joint_state(self) -> np.ndarray:
        """Arm joint positions ``(dof,)`` float64, simulator order."""
        return np.array(self.rs_env.sim.data.qpos[self._qpos_idx], dtype=np.float64)

    def fk_T_canonical_tcp(self, q: np.ndarray | None = None) -> np.ndarray:
        """TCP pose ``(4, 4)`` in the canonical frame by URDF FK (simulator site if no config)."""
        if self._kin is None:
            return self.sim_T_canonical_site()
        return np.asarray(self._kin.fk(self.joint_state() if q is None else q))

    def gripper_width(self) -> float:
        idx, q0, q1, w0, w1 = self._gripper_map
        if q0 == q1:
            return 0.0
        q = float(self.rs_env.sim.data.qpos[idx])
        frac = np.clip((q - q0) / (q1 - q0), 0.0, 1.0)
        return float(w0 + frac * (w1 - w0))

    # ---------------------------------------------------------------- observations
    def _object_state(self) -> np.ndarray:
        sim = self.rs_env.sim
        T_cw = _inv(self.T_world_canonical)
        out = []
        for obj in self.task.objects:
            if obj.kind == "bin_target":
                env = self.rs_env
                pos = np.array(env.target_bin_placements[env.object_to_id[obj.sim_name]])
                T_wo = _pose(pos, np.eye(3))
            else:
                bid = sim.model.body_name2id(obj.sim_name)
                T_wo = _pose(sim.data.body_xpos[bid], sim.data.body_xmat[bid].reshape(3, 3))
            out.append(pose_to_vec7(T_cw @ T_wo))
        return np.concatenate(out).astype(np.float32)

    def _observe(self, rs_obs: dict[str, Any]) -> dict[str, np.ndarray]:
        # body / site poses after mj_step lag qpos by one substep; recompute them from qpos so that
        # object_state and the simulator's grip site match joint_state exactly
        import mujoco

        sim = self.rs_env.sim
        mujoco.mj_kinematics(sim.model._model, sim.data._data)
        q = self.joint_state()
        T = self.fk_T_canonical_tcp(q)
        self._T_canonical_tcp = T
        obs: dict[str, np.ndarray] = {}
        for key in self.cameras:
            img = rs_obs[f"{CAMERAS[key]}_image"]
            obs[key] = np.ascontiguousarray(img[::-1])
        state = np.concatenate([pose_to_vec7(T), [self.gripper_width()]])
        obs["state"] = state.astype(np.float32)
        obs["joint_state"] = q.astype(np.float32)
        obs["object_state"] = self._object_state()
        return obs

    # ---------------------------------------------------------------- gymnasium API
    def _seed_robosuite(self) -> None:
        rng = np.random.default_rng(int(self.np_random.integers(0, 2**63 - 1)))
        env = self.rs_env
        env.rng = rng
        stack = [getattr(env, "placement_initializer", None)]
        while stack:
            sampler = stack.pop()
            if sampler is None:
                continue
            sampler.rng = rng
            stack.extend(getattr(sampler, "samplers", {}).values())

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        if seed is None and self._seed is not None:
            seed, self._seed = self._seed, None
        super().reset(seed=seed)
        self._seed_robosuite()
        rs_obs = self.rs_env.reset()
        if self.task.placement is not None:
            self._replace_objects()
            rs_obs = self.rs_env._get_observations(force_update=True)
        self._step = 0
        T_site = self.sim_T_canonical_site()
        T_tcp = self.fk_T_canonical_tcp()
        self.T_site_tcp = _inv(T_site) @ T_tcp
        self.tracker.reset(T_tcp)
        obs = self._observe(rs_obs)
        return obs, self._info(np.zeros(6 + self._gripper_dof, np.float32), False)

    def command_for(self, action: np.ndarray) -> np.ndarray:
        """Update the target by ``action  # (7,)`` and return the robosuite command it gives."""
        self.tracker.update(action, self._T_canonical_tcp)
        T_command = self.tracker.command_pose()
        T_world_site = self.T_world_canonical @ T_command @ _inv(self.T_site_tcp)
        grip = gripper_to_robosuite(float(action[6]))
        return np.concatenate(
            [
                T_world_site[:3, 3],
                matrix_to_rotvec(T_world_site[:3, :3]),
                [grip] * self._gripper_dof,
            ]
        ).astype(np.float64)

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
        rs_obs, _, _, _ = self.rs_env.step(raw)
        self._step += 1
        success = bool(self.rs_env._check_success())
        obs = self._observe(rs_obs)
        truncated = self._step >= self.horizon and not success
        return obs, float(success), success, truncated, self._info(raw, success)

    def _info(self, raw: np.ndarray, success: bool) -> dict[str, Any]:
        sim = self.rs_env.sim
        return {
            "raw_action": np.asarray(raw, dtype=np.float32),
            "success": success,
            "joint_state": self.joint_state().astype(np.float32),
            "gripper_qpos": np.array(sim.data.qpos[self._gripper_qpos_idx], dtype=np.float32),
            "language_instruction": self.language_instruction,
        }

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode != "rgb_array":
            return None
        img = self.rs_env.sim.render(
            width=self.image_size, height=self.image_size, camera_name="agentview"
        )
        return np.ascontiguousarray(img[::-1])

    def close(self) -> None:
        env = getattr(self, "rs_env", None)
        if env is not None:
            env.close()
            self.rs_env = None
