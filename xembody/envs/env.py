"""``XEmbodyEnv``: one robosuite arm and task as a Gymnasium environment in the common spaces.

The robosuite backend of :class:`~xembody.envs.base.SimArmEnv` (spaces, state assembly, step and
reset bookkeeping and the recorded accessors are the base's); this module holds what is
robosuite's: building the scene and its OSC controller, the gripper servo and its calibration, and
the canonical start by inverse kinematics.

Observation (``Dict``):

- ``image``, ``wrist_image``: uint8 ``(H, W, 3)``, upright (row 0 is the top); rgb mode only;
- ``state``  # (8,) float32: ``[x, y, z, qx, qy, qz, qw, gripper_width]``, assembled by
  :mod:`xembody.normalize.state` from the joints (docs/conventions.md, "8-D state"): the TCP pose
  in the canonical base frame by URDF forward kinematics of ``joint_state`` and the gap between
  the finger pads in metres (the same function the dataset's state comes from);
- ``joint_state``  # (dof,) float32: the simulator's arm joint positions (native order);
- ``object_state``  # (7 * n_objects,) float32: each task object's position and xyzw quaternion in
  the canonical base frame.

Action: ``Box([-1]*6 + [0], [1]*7)``, the scaled common action of docs/conventions.md (0.05 m,
0.5 rad per unit; gripper 1 = open, 0 = closed). A :class:`~xembody.envs.control.TargetPoseTracker` integrates
it into a target TCP pose, sent to robosuite's OSC as an absolute world-frame goal for its grip site
(``raw_action = [site position (3), site rotation vector (3), gripper command]``, float64). The
gripper is position-controlled on one physical scale (:mod:`xembody.envs.gripper_control`): an
opening ``o >= 0.5`` opens every gripper to 80 mm (or its widest), ``o < 0.5`` closes it fully;
the raw gripper entry is the command sent to robosuite's actuators, -1 = fully open, +1 = fully
closed.

The canonical base frame in the simulator is the pose of the robot's base body ``robot0_base``
(the mount: z up, x towards the table, identical placement for every built-in arm), so the task's
objects have the same distribution in the canonical frame on every arm.

Start (docs/conventions.md, "Task geometry"): with ``start="canonical"`` (the default) every reset
places the arm by inverse kinematics on its registry URDF at the task's start TCP pose
(:attr:`~xembody.tasks.TaskSpec.start_position`, gripper pointing down) moved by a seeded
perturbation that depends only on the episode seed, so every arm starts from the same TCP pose for
the same seed. ``start="native"`` keeps robosuite's initial joints and its joint noise.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Unpack

import numpy as np

from xembody.envs.base import EnvOptions, SimArmEnv, pose_matrix, rigid_inverse
from xembody.envs.gripper_control import GripperCalibration, GripperServo, calibrate_gripper
from xembody.envs.rendering import apply_fast_rendering, cameras_off
from xembody.envs.robots import SimRobot, resolve_robot
from xembody.errors import ConfigError, EnvError, check_choice
from xembody.normalize.rotations import matrix_to_rotvec, rotvec_to_matrix
from xembody.sim.overlaps import Overlap
from xembody.tasks import START_MODES, TaskSpec, get_task, robosuite_tasks

#: Observation key -> robosuite camera name.
CAMERAS: dict[str, str] = {"image": "agentview", "wrist_image": "robot0_eye_in_hand"}
#: OSC stiffness for target tracking (see ``xembody robots calibrate``): stiff in position (small
#: tracking lag), softer in orientation (stiff orientation gains saturate the 9 N m wrists of
#: Sawyer and push the TCP centimetres off its path).
DEFAULT_KP: tuple[float, ...] = (1000.0, 1000.0, 1000.0, 200.0, 200.0, 200.0)
DEFAULT_DAMPING = 1.0


#: robosuite grippers integrate the +-1 command at ``speed`` per step; all but the Jaco hand use
#: 0.2 (closed in ~10 steps). Slower ones are raised to this for the calibration's drives with
#: robosuite's own command (the servo of gripper_control moves at its own speed).
GRIPPER_SPEED = 0.2


#: Seed of robosuite's model construction (scene randomization drawn once per env).
MODEL_SEED = 0

#: random IK starts tried when the nominal start's solution touches something, or keeps too
#: little joint range for the task's grasp poses
START_IK_SEEDS = 64
#: the least range (rad, or m for a prismatic joint) the nominal start's posture must leave every
#: joint at the task's start and grasp poses (:meth:`XEmbodyEnv.limit_margin`); below it the
#: contact-free start with the most range is taken instead
START_LIMIT_MARGIN = 0.1
#: per process: (robosuite robot, gripper) -> (gripper calibration, open gripper joints)
_GRIPPER_CALIBRATIONS: dict[tuple[str, str], tuple[GripperCalibration, np.ndarray]] = {}


def _normalize_gripper_speed(gripper: Any) -> None:
    """Raise a robosuite gripper's per-step speed to :data:`GRIPPER_SPEED` (Jaco: 0.01)."""
    cls = type(gripper)
    speed = getattr(gripper, "speed", GRIPPER_SPEED)
    if isinstance(speed, (int, float)) and speed < GRIPPER_SPEED:
        gripper.__class__ = type(cls.__name__, (cls,), {"speed": property(lambda _: GRIPPER_SPEED)})


class XEmbodyEnv(SimArmEnv):
    """A robosuite task on one robot, observed and commanded in the common spaces.

    The robosuite environment is ``self.rs_env`` (composition); the common plumbing is
    :class:`~xembody.envs.base.SimArmEnv`'s. See the module docstring.
    """

    CAMERAS = CAMERAS

    def __init__(
        self,
        task: str = "Lift",
        robot: str = "panda",
        *,
        registry: str | None = None,
        kp: float | Sequence[float] = DEFAULT_KP,
        damping_ratio: float = DEFAULT_DAMPING,
        start: str = "canonical",
        **options: Unpack[EnvOptions],
    ) -> None:
        check_choice("start", start, START_MODES)
        self.start = start
        self.task: TaskSpec = get_task(task)
        if self.task.robosuite_env is None:
            raise ConfigError(
                f"task {task!r}: no robosuite scene (it runs on Fetch only); robosuite tasks: "
                f"{sorted(robosuite_tasks())}"
            )
        self.robot: SimRobot = resolve_robot(robot, registry)
        self._configure(**options)
        self.rs_env = self._build(kp, damping_ratio)
        # robosuite's ``sim.model.get_xml()`` is MuJoCo's mj_saveLastXML: the model parsed *last in
        # the process*, which is another env's once a second one is built. Take it now, while it
        # is still this env's.
        self._model_xml: str = self.rs_env.sim.model.get_xml()
        rob = self.rs_env.robots[0]
        self._rob = rob
        gripper = rob.gripper["right"]
        _normalize_gripper_speed(gripper)
        self._gripper = gripper
        self._gripper_dof = int(gripper.dof)
        self.raw_action_dim = 6 + self._gripper_dof
        root = self.rs_env.sim.model.body_name2id(rob.robot_model.root_body)
        self._bind(
            qpos_index=np.array(rob._ref_joint_pos_indexes),
            qvel_index=np.array(rob._ref_joint_vel_indexes),
            gripper_qpos_index=np.array(rob._ref_gripper_joint_pos_indexes["right"]),
            frame_bodies=(root, root),
            grip_site=int(rob.eef_site_id["right"]),
            simulator=f"robosuite {self.robot.robosuite_robot}",
        )
        self._check_gripper_joints()
        #: body pairs of a registered URDF arm's model that penetrate at every joint configuration,
        #: excluded from collision (:mod:`xembody.sim.overlaps`); the built-ins have none
        self.overlaps: tuple[Overlap, ...] = getattr(rob.robot_model, "overlaps", ())
        self.T_site_tcp = np.eye(4)
        self._q_start_nominal: np.ndarray | None = None
        self._built_contacts: set[str] | None = None
        self._scratch: Any = None  # MjData for the contact checks (never the simulated one)
        #: robosuite's initial arm joints (the canonical start overwrites ``init_qpos`` per reset)
        self._home_qpos = np.array(self._rob.init_qpos, dtype=np.float64)
        if self.start == "canonical" and self._kin is None:
            raise EnvError(
                f"robot {self.robot.name!r}: start='canonical' needs a registry entry (URDF) for "
                "inverse kinematics; use start='native'"
            )
        calibration, q_open = self._calibrate_gripper()
        self.servo = GripperServo(calibration)
        self._gripper_command = calibration.c_open.copy()
        if self.start == "canonical":
            self._start_gripper_open(q_open)
        self._define_spaces(self.task.object_state_dim)

    # ---------------------------------------------------------------- construction
    def _build(self, kp: float | Sequence[float], damping_ratio: float) -> Any:
        from xembody.sim.runtime import import_robosuite

        rs = import_robosuite()
        from robosuite.controllers import load_composite_controller_config

        ctrl = load_composite_controller_config(
            controller="BASIC", robot=self.robot.robosuite_robot
        )
        parts = ctrl["body_parts"]
        arm = parts["right"] if "right" in parts else parts["arms"]["right"]
        gains = np.broadcast_to(np.asarray(kp, dtype=np.float64), (6,)).copy()
        cfg = self.robot.config
        if cfg is not None and cfg.simulator is not None and cfg.simulator.backend == "mujoco_urdf":
            from xembody.sim.urdf_robot import orientation_gain

            gains[3:] *= orientation_gain(cfg)  # the wrist as stiff as the built-ins'
        arm.update(
            type="OSC_POSE",
            input_type="absolute",
            input_ref_frame="world",
            kp=gains.tolist(),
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
                # canonical start: the seeded TCP perturbation replaces robosuite's joint noise
                **({"initialization_noise": None} if self.start == "canonical" else {}),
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
        obj = next(o for o in env.model.mujoco_objects if o.name == name)
        sim = env.sim
        adr = sim.model.get_joint_qpos_addr(obj.joints[0])[0]
        sim.data.qpos[adr] = self.np_random.uniform(x0, x1)
        sim.data.qpos[adr + 1] = self.np_random.uniform(y0, y1)
        sim.data.qvel[sim.model.get_joint_qvel_addr(obj.joints[0])[0] :][:6] = 0.0
        sim.forward()

    def _check_gripper_joints(self) -> None:
        """The simulated gripper's joints must be the registry's ``gripper.joint_names``, in order.

        The state's gripper width is computed from them (:func:`gripper_widths`), as in the
        dataset, so a mismatch would silently give another width.
        """
        cfg = self.robot.config
        if cfg is None or not cfg.gripper.joint_names:
            return
        gripper = self._rob.gripper["right"]
        sim = [j.removeprefix(gripper.naming_prefix) for j in gripper.joints]
        want = list(cfg.gripper.joint_names)
        if sim[: len(want)] != want:
            raise EnvError(
                f"robot {cfg.name!r}: registry field 'gripper.joint_names' = {want} does not match "
                f"the simulated gripper's joints {sim}"
            )

    # ---------------------------------------------------------------- the simulator
    @property
    def model(self) -> Any:
        """The MuJoCo ``MjModel`` of the scene (robosuite's ``sim.model._model``)."""
        return self.rs_env.sim.model._model

    @property
    def data(self) -> Any:
        """The MuJoCo ``MjData`` of the scene (robosuite's ``sim.data._data``)."""
        return self.rs_env.sim.data._data

    def model_xml(self) -> str:
        """This scene's MJCF as one string (as MuJoCo parsed it at construction), for replay."""
        return self._model_xml

    def _object_poses_world(self) -> list[np.ndarray]:
        sim = self.rs_env.sim
        out = []
        for obj in self.task.objects:
            if obj.kind == "bin_target":
                env = self.rs_env
                pos = np.array(env.target_bin_placements[env.object_to_id[obj.sim_name]])
                out.append(pose_matrix(pos, np.eye(3)))
            else:
                bid = sim.model.body_name2id(obj.sim_name)
                out.append(
                    pose_matrix(sim.data.body_xpos[bid], sim.data.body_xmat[bid].reshape(3, 3))
                )
        return out

    def _images(self, backend_obs: Any) -> dict[str, np.ndarray]:
        # robosuite renders the cameras in its own step (bottom row first)
        return {
            k: np.ascontiguousarray(backend_obs[f"{CAMERAS[k]}_image"][::-1]) for k in self.cameras
        }

    def _render_camera(self, camera: str) -> np.ndarray:
        img = self.rs_env.sim.render(
            width=self.image_size, height=self.image_size, camera_name=camera
        )
        return np.ascontiguousarray(img[::-1])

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

    def _reset_backend(self) -> Any:
        self._seed_robosuite()
        if self.start == "canonical":
            self._rob.init_qpos = self.start_joints(self.start_pose_for_episode())
        rs_obs = self.rs_env.reset()
        calibration = self.servo.calibration
        if self.start == "canonical":  # held at opening 1.0 (see _start_gripper_open)
            self.servo.t = self.servo.target(1.0)
            self._gripper.current_action = calibration.command(self.servo.t)
        else:  # robosuite's own reset command (zeros: half closed)
            self.servo.t = calibration.t_of_command(np.asarray(self._gripper.current_action))
        if self.task.placement is not None:
            self._replace_objects()
            rs_obs = self.rs_env._get_observations(force_update=True)
        self.T_site_tcp = rigid_inverse(self.sim_T_canonical_site()) @ self.fk_T_canonical_tcp()
        return rs_obs

    def _calibrate_gripper(self) -> tuple[GripperCalibration, np.ndarray]:
        """(free-space command -> gap table, gripper joints at opening 1.0), once per process.

        Measured with the arm held at its reset pose (see :mod:`xembody.envs.gripper_control`).
        """
        key = (self.robot.robosuite_robot, self.robot.robosuite_gripper)
        if key in _GRIPPER_CALIBRATIONS:
            return _GRIPPER_CALIBRATIONS[key]
        env = self.rs_env
        env.reset()
        d = env.sim.data
        site_pos = np.array(d.site_xpos[self._site_id])
        site_rot = matrix_to_rotvec(np.array(d.site_xmat[self._site_id]).reshape(3, 3))

        def step(grip: float, n: int) -> None:
            hold = np.concatenate([site_pos, site_rot, [grip] * self._gripper_dof])
            for _ in range(n):
                env.step(hold)

        def drive(sign: float) -> np.ndarray:
            step(sign, 40)
            return np.array(self._gripper.current_action, dtype=np.float64)

        def set_command(c: np.ndarray) -> None:
            self._gripper.current_action = np.array(c, dtype=np.float64)

        def gap_after_step() -> float:
            step(0.0, 1)
            return self.gripper_width()

        with cameras_off(env):  # nothing is observed: no frame to render on these steps
            calibration = calibrate_gripper(set_command, drive, gap_after_step)
            # the start: the fingers settled where opening 1.0 (the experts' "open") holds them
            set_command(calibration.command(GripperServo(calibration).target(1.0)))
            step(0.0, 30)
        q_open = np.array(d.qpos[self._gripper_qpos_idx], dtype=np.float64)
        _GRIPPER_CALIBRATIONS[key] = (calibration, q_open)
        return calibration, q_open

    def _start_gripper_open(self, q_open: np.ndarray) -> None:
        """Make every reset start with the fingers fully open (the canonical start).

        robosuite resets some grippers half open (panda: 41 mm, about the width of a grasped
        cube) and others fully open (Robotiq: 99 mm), and every gripper's command integrator to
        "half closed". The joint positions at opening 1.0 (80 mm, or the gripper's widest) from the
        calibration become the gripper's reset positions; :meth:`reset` starts the servo there.
        """
        gripper = self._gripper
        cls = type(gripper)
        gripper.__class__ = type(
            cls.__name__, (cls,), {"init_qpos": property(lambda _: q_open.copy())}
        )

    # ---------------------------------------------------------------- canonical start
    def start_pose_for_episode(self) -> np.ndarray:
        """The seeded start TCP pose ``(4, 4)`` of this episode (canonical frame).

        The task's start pose moved by the task's perturbation, drawn from the episode's generator
        only (no robot-specific draw), so every arm gets the same pose for the same seed.
        """
        pos_std, rot_std = self.task.start_noise
        dp = np.clip(self.np_random.normal(0.0, pos_std, 3), -2 * pos_std, 2 * pos_std)
        dr = np.clip(self.np_random.normal(0.0, rot_std, 3), -2 * rot_std, 2 * rot_std)
        T = self.task.start_pose()
        T[:3, :3] = rotvec_to_matrix(dr) @ T[:3, :3]
        T[:3, 3] += dp
        return T

    def start_joints(self, T_start: np.ndarray) -> np.ndarray:
        """Arm joints ``(dof,)`` whose URDF TCP is ``T_start  # (4, 4)`` (IK, checked).

        IK starts from the solution for the task's nominal start pose (:meth:`nominal_start`),
        so every episode keeps one elbow configuration. Where a solution touches the arm itself,
        the mount or the table (UR3 at LiftNear's start: a finger on its upper arm), it is
        replaced by the contact-free solution nearest the preferred joints among
        :data:`START_IK_SEEDS` random IK starts (:meth:`contact_free_ik`).
        """
        q, why = self.contact_free_ik(T_start, self.nominal_start(), max_iters=100)
        if q is None:
            raise EnvError(
                f"robot {self.robot.name!r}: perturbed start TCP {T_start[:3, 3].round(4).tolist()}"
                f" (gripper down): {why}"
            )
        return q

    def nominal_start(self) -> np.ndarray:
        """The arm joints ``(dof,)`` of the task's nominal start pose, found once per env.

        IK from robosuite's initial joints (the arm's usual posture), contact-free
        (:meth:`contact_free_ik`). Where that posture leaves a joint less than
        :data:`START_LIMIT_MARGIN` of its range at the task's start or grasp poses
        (:meth:`limit_margin`; Panda on LiftLow, elbow and wrist folded to their limits), the
        contact-free solution with the largest margin among :data:`START_IK_SEEDS` random IK
        starts is taken, if it has more. The OSC's null space holds the arm near these joints.
        """
        if self._q_start_nominal is not None:
            return self._q_start_nominal
        target = self.task.start_pose()
        q, why = self.contact_free_ik(target, self._home_qpos)
        if q is None:
            raise EnvError(
                f"robot {self.robot.name!r}: task {self.task.name!r} start TCP position "
                f"{list(self.task.start_position)} (gripper down): {why}; use start='native'"
            )
        if self.limit_margin(q) < START_LIMIT_MARGIN:
            q = max([q, *self._contact_free_solutions(target)], key=self.limit_margin)
        self._q_start_nominal = q
        return q

    def limit_margin(self, q: np.ndarray) -> float:
        """The least distance to a joint limit (rad or m) at joints ``q  # (dof,)`` and at the
        task's grasp poses solved by IK from them (:func:`~xembody.envs.reach.region_poses`;
        a pose not reached counts as no margin)."""
        from xembody.envs.reach import region_poses

        assert self._kin is not None
        lo, hi = self._kin.lower, self._kin.upper
        margin = float(np.min(np.minimum(q - lo, hi - q)))
        if self.task.reach_region is None:
            return margin
        targets, _ = region_poses(self.task.reach_region)
        solved = self._kin.ik(targets, q, max_iters=300)
        qs = np.asarray(solved.q)
        per_pose = np.min(np.minimum(qs - lo, hi - qs), axis=1)
        per_pose = np.where(np.asarray(solved.converged), per_pose, 0.0)
        return min(margin, float(per_pose.min()))

    def _contact_free_solutions(self, target: np.ndarray) -> list[np.ndarray]:
        """The contact-free IK solutions of ``target  # (4, 4)`` from :data:`START_IK_SEEDS`
        random joints within the limits (a fixed seed: the same list every time)."""
        assert self._kin is not None
        lo, hi = np.maximum(self._kin.lower, -np.pi), np.minimum(self._kin.upper, np.pi)
        seeds = np.random.default_rng(0).uniform(lo, hi, size=(START_IK_SEEDS, self._kin.dof))
        tried = self._kin.ik(np.repeat(target[None], len(seeds), 0), seeds, max_iters=300)
        return [
            np.asarray(q, dtype=np.float64)
            for q, ok in zip(np.asarray(tried.q), np.asarray(tried.converged), strict=True)
            if ok and not self.arm_contacts(q)
        ]

    def contact_free_ik(
        self, target: np.ndarray, q0: np.ndarray | None = None, *, max_iters: int = 300
    ) -> tuple[np.ndarray | None, str]:
        """``(joints (dof,), "")`` whose URDF TCP is ``target  # (4, 4)`` and whose arm touches
        nothing (:meth:`arm_contacts`): IK from ``q0`` (default robosuite's initial joints), else
        the contact-free solution nearest ``q0`` over :data:`START_IK_SEEDS` random IK starts;
        ``(None, why)`` when there is none."""
        assert self._kin is not None
        q0 = self._home_qpos if q0 is None else np.asarray(q0, dtype=np.float64)
        first = self._kin.ik(target, q0, max_iters=max_iters)
        if first.converged and not self.arm_contacts(np.asarray(first.q)):
            return np.asarray(first.q, dtype=np.float64), ""
        free = self._contact_free_solutions(target)
        if free:
            return min(free, key=lambda q: float(np.linalg.norm(q - q0))), ""
        touching = self.arm_contacts(np.asarray(first.q)) if first.converged else []
        if touching:
            return None, f"every IK solution touches {', '.join(touching)}"
        return None, (
            f"not reachable by IK (error {first.pos_err * 1e3:.1f} mm, "
            f"{np.degrees(first.rot_err):.2f} deg)"
        )

    def arm_contacts(self, q: np.ndarray) -> list[str]:
        """The body pairs (``"a-b"``) the arm or its open gripper touches at joints
        ``q  # (dof,)``, deeper than 1 mm, in a scratch copy of the scene. Left out: the task's
        free objects (the cube), and the pairs that touch at robosuite's initial joints, which
        belong to the arm's build (the Robotiq linkages, z1's gripper on its wrist link)."""
        if self._built_contacts is None:
            self._built_contacts = set(self._contacts(self._home_qpos))
        return [c for c in self._contacts(q) if c not in self._built_contacts]

    def _contacts(self, q: np.ndarray, depth: float = 1e-3) -> list[str]:
        import mujoco

        m = self.model
        if self._scratch is None:
            self._scratch = mujoco.MjData(m)
        d = self._scratch
        d.qpos[:] = self.data.qpos
        d.qpos[self._qpos_idx] = q
        d.qpos[self._gripper_qpos_idx] = self._gripper.init_qpos
        mujoco.mj_forward(m, d)
        free = mujoco.mjtJoint.mjJNT_FREE

        def body(g: int) -> tuple[str, bool, bool]:
            b = int(m.geom_bodyid[g])
            name = m.body(b).name
            root = int(m.body_rootid[b])
            loose = m.body_jntnum[root] > 0 and m.jnt_type[m.body_jntadr[root]] == free
            return name, name.startswith(("robot0_", "gripper0_")), bool(loose)

        out = []
        for c in d.contact[: d.ncon]:
            (n1, arm1, loose1), (n2, arm2, loose2) = body(c.geom1), body(c.geom2)
            if (arm1 or arm2) and not (loose1 or loose2) and c.dist < -depth:
                out.append(f"{n1}-{n2}")
        return sorted(set(out))

    def command_for(self, action: np.ndarray) -> np.ndarray:
        """Update the target by ``action  # (7,)`` and return the robosuite command it gives."""
        self.tracker.update(action, self._T_canonical_tcp)
        T_command = self.tracker.command_pose()
        T_world_site = self.T_world_canonical @ T_command @ rigid_inverse(self.T_site_tcp)
        self._gripper_command = self.servo.step(float(action[6]))
        grip = self.servo.native
        return np.concatenate(
            [
                T_world_site[:3, 3],
                matrix_to_rotvec(T_world_site[:3, :3]),
                [grip] * self._gripper_dof,
            ]
        ).astype(np.float64)

    def _step_backend(self, raw: np.ndarray) -> Any:
        # the servo's command goes straight into robosuite's gripper integrator; robosuite's own
        # gripper action 0 leaves it as set (current_action += speed * sign(0))
        self._gripper.current_action = self._gripper_command.copy()
        rs_action = raw.copy()
        rs_action[6:] = 0.0
        rs_obs, _, _, _ = self.rs_env.step(rs_action)
        return rs_obs

    def _success(self) -> bool:
        return bool(self.rs_env._check_success())

    def close(self) -> None:
        env = getattr(self, "rs_env", None)
        if env is not None:
            env.close()
            self.rs_env = None
