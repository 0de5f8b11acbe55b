"""``xembody robots check``: URDF kinematics against the simulator's own reading.

For a robot with a robosuite simulator spec (or gymnasium-robotics' Fetch, through
:mod:`xembody.sim.fetch_reference`), over ``samples`` random joint configurations drawn
uniformly within the config's joint limits:

- **pose**: ``Kinematics.fk(q)`` (``T_canonical_tcp``) against the grip site in the sim composed
  with the fixed site -> TCP rotation; position error in mm, rotation error (geodesic) in deg.
  The rotation is derived afresh from the finger pads at the home pose
  (``tcp_axes_from_geometry``), not read from the config, and the TCP origin is the grip site, so
  a pass means the URDF, both config transforms and the joint mapping agree with the sim.
- **TCP axes**: TCP z against the approach direction and TCP y against the finger closing
  direction, both measured from the finger pads in the sim (``SimReference.gripper_geometry``,
  gripper fully open; a URDF's own gripper at the opening that holds the Lift cube, since a jaw
  that swings open carries its centre sideways), as angles in deg (closing is sign-free).
- **gripper** (a registered URDF arm, ``mujoco_urdf``): driven open, closed and on the task's
  cube, then lifted (:func:`xembody.sim.gripper_drive.drive_gripper`): it must move, reach its
  registered width range and hold the cube.
- **base frame**: the sim base body's z axis is world up and canonical x points at the table
  (within ``TABLE_TOL_DEG``).
- **default pose**: the TCP orientation at robosuite's ``init_qpos``, reported as a quaternion and
  as its angle from the canonical "pointing down, fingers closing along y" orientation (180 deg
  about canonical x).

Joint ``i`` of the config is robosuite's ``robot_joints[i]`` (same order).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from xembody._text import format_table
from xembody.errors import ConfigError
from xembody.robots.config import RobotConfig
from xembody.robots.transforms import matrix_to_quat_xyzw
from xembody.sim.gripper_drive import GripperDrive, format_drives

__all__ = [
    "AXIS_TOL_DEG",
    "POS_TOL_MM",
    "ROT_TOL_DEG",
    "CheckReport",
    "RobotCheck",
    "check_robot",
    "check_robots",
]

POS_TOL_MM = 0.5
ROT_TOL_DEG = 0.05
#: TCP axes vs finger-pad geometry: catches swapped (90 deg) or flipped (180 deg) axes; the
#: three-finger Jaco's thumb sits a few mm off the index/pinky symmetry plane (about 5 deg).
AXIS_TOL_DEG = 10.0
#: Table centre vs canonical x, deg: robosuite's canonical x points at it by construction; Fetch's
#: (the robot base's forward axis) misses gymnasium-robotics' table centre by 0.59 deg.
TABLE_TOL_DEG = 1.0
#: Simulator backends the check can build (robosuite; gymnasium-robotics' Fetch; a registered URDF
#: made a robosuite robot, :mod:`xembody.sim.urdf_robot`).
CHECKED_BACKENDS = ("robosuite", "gymnasium_robotics", "mujoco_urdf")
#: The canonical TCP orientation: pointing down, fingers closing along canonical y.
R_TCP_DOWN = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class RobotCheck:
    """The check of one robot; errors are max / mean over the samples."""

    name: str
    simulator: str
    samples: int
    pos_err_max_mm: float
    pos_err_mean_mm: float
    rot_err_max_deg: float
    rot_err_mean_deg: float
    approach_err_max_deg: float
    closing_err_max_deg: float
    base_x_angle_deg: float
    base_z_angle_deg: float
    table_direction: tuple[float, float, float]
    home_quat_xyzw: tuple[float, float, float, float]
    home_angle_from_down_deg: float
    failures: tuple[str, ...]
    #: the gripper driven in the simulator (a registered URDF arm), else ``None``
    gripper: GripperDrive | None = None

    @property
    def passed(self) -> bool:
        return not self.failures


@dataclass(frozen=True)
class CheckReport:
    """Checks of several robots; :meth:`table` is what the CLI prints."""

    results: tuple[RobotCheck, ...]

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.results)

    def table(self) -> str:
        head = (
            "robot",
            "simulator",
            "n",
            "pos max mm",
            "pos mean mm",
            "rot max deg",
            "rot mean deg",
            "z~approach deg",
            "y~closing deg",
            "home TCP q_xyzw",
            "home vs down deg",
            "result",
        )
        rows = [head]
        for r in self.results:
            rows.append(
                (
                    r.name,
                    r.simulator,
                    str(r.samples),
                    f"{r.pos_err_max_mm:.6f}",
                    f"{r.pos_err_mean_mm:.6f}",
                    f"{r.rot_err_max_deg:.6f}",
                    f"{r.rot_err_mean_deg:.6f}",
                    f"{r.approach_err_max_deg:.2f}",
                    f"{r.closing_err_max_deg:.2f}",
                    "(" + ", ".join(f"{v:+.3f}" for v in r.home_quat_xyzw) + ")",
                    f"{r.home_angle_from_down_deg:.1f}",
                    "PASS" if r.passed else "FAIL",
                )
            )
        lines = format_table(rows)
        lines.append(
            f"pass: position <= {POS_TOL_MM} mm, rotation <= {ROT_TOL_DEG} deg, TCP axes within "
            f"{AXIS_TOL_DEG} deg of the finger-pad geometry, base z up and table in front"
        )
        drives = [r.gripper for r in self.results if r.gripper is not None]
        if drives:
            lines += ["", *format_drives(drives)]
        for r in self.results:
            for f in r.failures:
                lines.append(f"FAIL {r.name}: {f}")
        return "\n".join(lines)


def _angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    from xembody.robots.transforms import angle_between

    return np.degrees(angle_between(R_a, R_b))


def _vec_angle_deg(u: np.ndarray, v: np.ndarray, *, signed: bool) -> np.ndarray:
    c = np.sum(u * v, axis=-1)
    if not signed:
        c = np.abs(c)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def check_robot(config: RobotConfig, *, samples: int = 200, seed: int = 0) -> RobotCheck:
    """Check one robot against its robosuite model (see the module docstring)."""
    from xembody.robots.kinematics import kinematics_for
    from xembody.sim.reference import sim_reference, tcp_axes_from_geometry

    if config.simulator is None or config.simulator.backend not in CHECKED_BACKENDS:
        raise ConfigError(
            f"entry {config.name!r}, field 'simulator': the check needs a robosuite simulator "
            f"spec (or gymnasium_robotics), found {config.simulator!r}"
        )
    if samples < 1:
        raise ConfigError(f"samples: expected at least 1, found {samples}")
    sim: Any
    if config.simulator.backend == "gymnasium_robotics":
        from xembody.sim.fetch_reference import fetch_sim_reference

        sim = fetch_sim_reference(config.simulator.robot)
    else:
        robot, gripper = config.simulator.robot, config.simulator.gripper or "default"
        if config.simulator.backend == "mujoco_urdf":
            from xembody.sim.urdf_robot import register_urdf_robot

            robot, gripper = register_urdf_robot(config)
        sim = sim_reference(robot, gripper)
    kin = kinematics_for(config)
    failures: list[str] = []
    if len(sim.arm_joints) != config.dof:
        raise ConfigError(
            f"entry {config.name!r}, field 'joint_names': {config.dof} joints, but robosuite "
            f"{sim.robot} has {len(sim.arm_joints)} ({', '.join(sim.arm_joints)})"
        )
    rng = np.random.default_rng(seed)
    q = rng.uniform(kin.lower, kin.upper, size=(samples, config.dof))  # (N, dof)

    # the fixed site -> TCP rotation, derived from the finger pads at the home pose (independent
    # of the config); the TCP origin is the grip site itself
    q_home = sim.init_qpos
    grasp = None
    if config.simulator.backend == "mujoco_urdf" and config.simulator.gripper == "urdf":
        from xembody.normalize.gripper import width_to_joint_qpos
        from xembody.tasks import get_task

        grasp = width_to_joint_qpos(config.gripper, float(np.mean(get_task("Lift").grasp_size)))
    T_site_tcp = tcp_axes_from_geometry(sim.gripper_geometry(q_home, gripper_qpos=grasp)).T_site_tcp
    T_home = kin.fk(q_home)  # (4, 4)

    T_fk = kin.fk(q)  # (N, 4, 4) T_canonical_tcp
    T_sim = sim.grip_site_poses(q) @ T_site_tcp  # (N, 4, 4)
    pos_err = np.linalg.norm(T_fk[:, :3, 3] - T_sim[:, :3, 3], axis=-1) * 1e3
    rot_err = _angle_deg(T_fk[:, :3, :3], T_sim[:, :3, :3])
    if pos_err.max() > POS_TOL_MM:
        failures.append(f"position error {pos_err.max():.4f} mm > {POS_TOL_MM} mm")
    if rot_err.max() > ROT_TOL_DEG:
        failures.append(f"rotation error {rot_err.max():.4f} deg > {ROT_TOL_DEG} deg")

    geom = sim.gripper_geometry(q, gripper_qpos=grasp)
    approach_err = _vec_angle_deg(T_fk[:, :3, 2], geom.approach, signed=True)
    closing_err = _vec_angle_deg(T_fk[:, :3, 1], geom.closing, signed=False)
    if approach_err.max() > AXIS_TOL_DEG:
        failures.append(
            f"TCP z is {approach_err.max():.2f} deg from the approach direction (> {AXIS_TOL_DEG})"
        )
    if closing_err.max() > AXIS_TOL_DEG:
        failures.append(
            f"TCP y is {closing_err.max():.2f} deg from the closing direction (> {AXIS_TOL_DEG})"
        )

    bf = sim.base_frame_check
    if bf.base_z_angle_deg > 1e-3:
        failures.append(f"base body z axis is {bf.base_z_angle_deg:.4f} deg from world up")
    lateral_deg = float(np.degrees(np.arctan2(abs(bf.table_direction[1]), bf.table_direction[0])))
    if not (bf.table_found and bf.table_direction[0] > 0 and lateral_deg < TABLE_TOL_DEG):
        failures.append(f"table is not straight ahead of the base (direction {bf.table_direction})")

    drive = None
    if config.simulator.backend == "mujoco_urdf" and config.gripper.type != "none":
        from xembody.sim.gripper_drive import drive_gripper

        drive = drive_gripper(config)
        failures.extend(f"gripper: {f}" for f in drive.failures)

    q_xyzw = matrix_to_quat_xyzw(T_home[:3, :3])
    return RobotCheck(
        name=config.name,
        simulator=f"{sim.robot}+{sim.gripper}",
        samples=samples,
        pos_err_max_mm=float(pos_err.max()),
        pos_err_mean_mm=float(pos_err.mean()),
        rot_err_max_deg=float(rot_err.max()),
        rot_err_mean_deg=float(rot_err.mean()),
        approach_err_max_deg=float(approach_err.max()),
        closing_err_max_deg=float(closing_err.max()),
        base_x_angle_deg=bf.base_x_angle_deg,
        base_z_angle_deg=bf.base_z_angle_deg,
        table_direction=bf.table_direction,
        home_quat_xyzw=tuple(float(v) for v in q_xyzw),  # type: ignore[arg-type]
        home_angle_from_down_deg=float(_angle_deg(T_home[:3, :3], R_TCP_DOWN)),
        failures=tuple(failures),
        gripper=drive,
    )


def check_robots(
    configs: Iterable[RobotConfig], *, samples: int = 200, seed: int = 0
) -> CheckReport:
    """Check several robots (each with a robosuite simulator spec)."""
    return CheckReport(tuple(check_robot(c, samples=samples, seed=seed) for c in configs))


def simulated(configs: Sequence[RobotConfig]) -> list[RobotConfig]:
    """The configs that have a simulator spec the check can build."""
    return [
        c for c in configs if c.simulator is not None and c.simulator.backend in CHECKED_BACKENDS
    ]
