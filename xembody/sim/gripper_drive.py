"""``xembody robots check``, the gripper: does it open, close to its range and hold the task's cube?

The gripper model the simulator attaches to the arm (robosuite's, or a URDF's own,
:mod:`xembody.sim.urdf_robot`) is mounted, pointing down, on a vertical slide above robosuite's
Lift table (the slide's position servo stands in for the arm; gravity on it is compensated), with
a cube of the task's size (:attr:`~xembody.tasks.TaskSpec.grasp_size`, the middle of its range;
robosuite's cube density and friction). :func:`drive_gripper` commands it through the gripper's
own robosuite command (-1 fully open, +1 fully closed, each servo over its control range):

1. **open** and **closed** in free space (the cube aside), :data:`SETTLE_S` each: the pad gap
   measured in the simulator (:func:`~xembody.sim.jaw_gap.ray_gap` between the left and right
   jaws' geoms, robosuite's ``important_geoms``, at the TCP) against the registered width range,
   and against the state's width from the gripper joints (``gripper_widths``: the URDF's pad FK
   or the registry's map), each within :data:`GAP_TOL`;
2. **on the cube**: the TCP 5 mm above the cube's centre (where the experts grasp), the jaws open,
   then closed until the width settles: the measured gap against the state's width (within
   :data:`GAP_TOL`) and against the cube;
3. **lift**: the slide raises the gripper :data:`LIFT_M` (5 cm) in :data:`LIFT_S` and holds it
   :data:`HOLD_S`: the cube must rise with it (:data:`HELD_RISE`) and stay.

A gripper that does not move, does not reach its registered range or does not hold the cube
fails, with the numbers (:attr:`GripperDrive.failures`). The jaws' geoms are put in geom groups of
their own so the rays see them alone.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any

import numpy as np

from xembody.robots.config import RobotConfig

__all__ = [
    "GAP_TOL",
    "HELD_RISE",
    "LIFT_M",
    "GripperDrive",
    "drive_gripper",
    "format_drives",
    "gripper_kind",
    "robosuite_gripper",
]

#: How far (m) a measured gap may lie from the registered range and from the state's width.
GAP_TOL = 0.002
#: How far (m) the gripper is lifted with the cube. It holds the cube when the cube rises at
#: least ``HELD_RISE`` of that with it (it left the table in the jaws; a one-jaw grasp slides
#: further in them than two fingers' while the lift starts) and sinks back no more than
#: ``SINK_TOL`` (m) while held.
LIFT_M = 0.05
HELD_RISE = 0.5
SINK_TOL = 0.002
#: Simulated seconds: each free-space command; the longest close on the cube; the lift; the hold.
SETTLE_S = 1.0
CLOSE_S = 1.5
LIFT_S = 0.25
HOLD_S = 0.5
#: The TCP's height above the cube's centre at the grasp (the experts' ``grasp_dz``).
GRASP_DZ = 0.005
#: The width has settled on the cube when it changed by less than this (m) in :data:`SETTLE_DT`.
SETTLED_M = 0.0005
SETTLE_DT = 0.05
#: How high (m) above the grasp the gripper opens and closes in free space.
ABOVE_M = 0.10
#: Geom groups of the left and right jaws (rays see one jaw at a time).
_LEFT, _RIGHT = 4, 5
#: Height (m, world) of robosuite's Lift table top, and the cube's place in free space.
_TABLE_TOP = 0.8
_ASIDE = np.array([0.3, 0.0])


@dataclass(frozen=True)
class GripperDrive:
    """The gripper of one robot driven in the simulator (module docstring); widths in m.

    ``*_gap``: measured between the jaws in the simulator; ``*_width``: the state's width from the
    gripper joints then; ``cube``: the cube's edge; ``rise``: how far the cube rose while the
    gripper rose :data:`LIFT_M`; ``close_s``: simulated seconds from the close command on the cube
    to the settled width."""

    robot: str
    gripper: str
    kind: str
    registered: tuple[float, float]
    open_gap: float
    open_width: float
    closed_gap: float
    closed_width: float
    cube: float
    held_gap: float
    held_width: float
    close_s: float
    rise: float
    failures: tuple[str, ...]
    #: from the TCP to the left and to the right jaw's face (m), jaws open at the grasp: how far
    #: an aim may miss the cube's centre each way before a jaw lands on it (a parallel gripper's
    #: two are equal)
    clearance: tuple[float, float] = (math.nan, math.nan)
    #: how far (m) closing moved the cube on the table: along the closing axis (world y), and
    #: down (into the table; positive)
    pushed: tuple[float, float] = (0.0, 0.0)

    @property
    def passed(self) -> bool:
        return not self.failures


def robosuite_gripper(config: RobotConfig) -> str:
    """The robosuite gripper (``GRIPPER_MAPPING`` name) the simulator attaches to ``config``'s arm."""
    sim = config.simulator
    assert sim is not None
    if sim.backend == "mujoco_urdf":
        from xembody.sim.urdf_robot import register_urdf_robot

        return register_urdf_robot(config)[1]
    if sim.gripper and sim.gripper != "default":
        return sim.gripper
    from robosuite.models.robots.robot_model import REGISTERED_ROBOTS

    return str(REGISTERED_ROBOTS[sim.robot]().default_gripper["right"])


def gripper_kind(config: RobotConfig) -> str:
    """``"one jaw (revolute)"``, ``"two fingers, mimic (prismatic)"``, ... for a URDF's own gripper
    (from its joints: those that drive a jaw, and their ``<mimic>`` followers); the robosuite
    gripper's name for the others."""
    sim = config.simulator
    if sim is None or sim.backend != "mujoco_urdf" or sim.gripper != "urdf":
        return robosuite_gripper(config) if sim is not None else config.gripper.type
    from xembody.robots.gripper_joints import gripper_joints
    from xembody.robots.urdf_model import load_urdf

    model = load_urdf(config.urdf_path)
    g = config.gripper
    listed = [n for n in g.joint_names if model.joints[n].mimic not in g.joint_names]
    found = gripper_joints(config.urdf_path, model.joints, listed, (g.qpos_closed, g.qpos_open))
    types = sorted({model.joints[j.name].type for j in found})
    driven = [j for j in found if j.driven]
    how = "one jaw" if len(found) == 1 else "two fingers" if len(found) == 2 else "fingers"
    if len(found) > 1 and len(driven) == 1:
        how += ", mimic"
    return f"{how} ({'/'.join(types)})"


def _scene(gripper: Any, cube_half: float) -> Any:
    """The MJCF model: table, cube (free), ``mount`` on a vertical slide with the gripper."""
    from robosuite.models import MujocoWorldBase
    from robosuite.models.arenas.table_arena import TableArena
    from robosuite.models.objects import BoxObject

    world = MujocoWorldBase()
    world.merge(
        TableArena(table_full_size=(0.8, 0.8, 0.05), table_friction=(1, 0.005, 0.0001),
                   table_offset=(0, 0, 0.8), has_legs=False)
    )  # fmt: skip
    lift = ET.SubElement(world.worldbody, "body", {"name": "lift", "pos": "0 0 0"})
    ET.SubElement(
        lift, "joint", {"name": "mount_z", "type": "slide", "axis": "0 0 1", "damping": "0"}
    )
    ET.SubElement(lift, "inertial", {"pos": "0 0 0", "mass": "1", "diaginertia": "0.01 0.01 0.01"})
    ET.SubElement(lift, "body", {"name": "mount", "pos": "0 0 1.2"})
    for side, group in (("left_finger", _LEFT), ("right_finger", _RIGHT)):
        for geom in gripper.worldbody.iter("geom"):
            if geom.get("name") in set(gripper.important_geoms[side]):
                geom.set("group", str(group))
    world.merge(gripper, merge_body="mount")
    ET.SubElement(
        world.actuator, "position",
        {"name": "mount_servo", "joint": "mount_z", "kp": "20000", "dampratio": "1",
         "ctrlrange": "-1 1", "ctrllimited": "true"},
    )  # fmt: skip
    cube = BoxObject(
        name="cube", size=[cube_half] * 3, rgba=[1, 0, 0, 1], friction=[1, 0.005, 0.0001]
    ).get_obj()
    cube.set("pos", f"{_ASIDE[0]} {_ASIDE[1]} {_TABLE_TOP + cube_half}")
    world.worldbody.append(cube)
    return world.get_model(mode="mujoco")


def drive_gripper(config: RobotConfig, *, task: str = "Lift") -> GripperDrive:
    """Drive ``config``'s simulated gripper with a cube of ``task``'s size (module docstring)."""
    import mujoco

    from xembody.normalize.state import gripper_widths
    from xembody.sim.jaw_gap import ray_clearance, ray_gap
    from xembody.sim.runtime import import_robosuite
    from xembody.sim.urdf_robot import tcp_from_pads
    from xembody.tasks import get_task

    import_robosuite()
    from robosuite.models.grippers import GRIPPER_MAPPING

    name = robosuite_gripper(config)
    gm = GRIPPER_MAPPING[name](idn=0)
    lo, hi = get_task(task).grasp_size
    cube = 0.5 * (lo + hi)
    # the mount turned so the TCP points down, closing along world y (the canonical TCP at the
    # gripper-down start): the TCP from the pads of the gripper model alone, jaws open
    from robosuite.models import MujocoWorldBase

    world = MujocoWorldBase()  # merging it de-duplicates its assets (robosuite's Robotiq models)
    world.merge(GRIPPER_MAPPING[name](idn=0))
    alone = world.get_model(mode="mujoco")
    posed = mujoco.MjData(alone)
    posed.qpos[[alone.jnt_qposadr[alone.joint(j).id] for j in gm.joints]] = gm.init_qpos
    mujoco.mj_kinematics(alone, posed)
    pads = gm.important_geoms
    T_mount_tcp = tcp_from_pads(alone, posed, pads["left_fingerpad"], pads["right_fingerpad"])
    model = _scene(gm, 0.5 * cube)
    data = mujoco.MjData(model)
    pre = gm.naming_prefix
    joints = [model.joint(pre + j).id for j in config.gripper.joint_names]
    qadr = [int(model.jnt_qposadr[j]) for j in joints]
    servos = [model.actuator(a).id for a in gm.actuators]
    mount_servo = model.actuator("mount_servo").id
    slide = int(model.jnt_dofadr[model.joint("mount_z").id])
    cube_adr = int(model.jnt_qposadr[model.joint("cube_joint0").id])
    left, right = gm.important_geoms["left_finger"], gm.important_geoms["right_finger"]

    def command(sign: float) -> np.ndarray:
        """robosuite's command ``sign`` held until the gripper's integrator settles, in ctrl units."""
        a = np.asarray(gm.format_action(np.full(gm.dof, sign)), dtype=np.float64)
        for _ in range(1000):
            b = np.asarray(gm.format_action(np.full(gm.dof, sign)), dtype=np.float64)
            if np.array_equal(a, b):
                break
            a = b
        low, high = model.actuator_ctrlrange[servos].T
        return 0.5 * (low + high) + 0.5 * (high - low) * a

    opened, closed = command(-1.0), command(1.0)
    mount = model.body("mount").id
    T_tcp = np.diag([1.0, -1.0, -1.0, 1.0])
    T_tcp[:3, 3] = (0.0, 0.0, _TABLE_TOP + 0.5 * cube + GRASP_DZ)
    T_mount = T_tcp @ np.linalg.inv(T_mount_tcp)
    from xembody.robots.transforms import matrix_to_quat_xyzw

    qx, qy, qz, qw = matrix_to_quat_xyzw(T_mount[:3, :3])
    model.body_pos[mount] = T_mount[:3, 3]
    model.body_quat[mount] = (qw, qx, qy, qz)
    mujoco.mj_resetData(model, data)
    data.qpos[qadr] = [o for _, o in config.gripper.qpos_pairs]
    steps = lambda seconds: max(1, round(seconds / model.opt.timestep))  # noqa: E731

    def run(n: int, ctrl: np.ndarray, z: float = 0.0) -> None:
        data.ctrl[servos] = ctrl
        data.ctrl[mount_servo] = z
        for _ in range(n):
            data.qfrc_applied[slide] = data.qfrc_bias[slide]  # the arm holds the gripper's weight
            mujoco.mj_step(model, data)

    def T_tcp_now() -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = data.xmat[mount].reshape(3, 3)
        T[:3, 3] = data.xpos[mount]
        return T @ T_mount_tcp

    def gap() -> float:
        tcp = T_tcp_now()
        c = np.mean([data.geom_xpos[model.geom(g).id] for g in right], axis=0) - np.mean(
            [data.geom_xpos[model.geom(g).id] for g in left], axis=0
        )
        closing = tcp[:3, 1] if c @ tcp[:3, 1] >= 0 else -tcp[:3, 1]
        return ray_gap(model, data, tcp[:3, 3], closing, tcp[:3, 2], _LEFT, _RIGHT)

    def clearance() -> tuple[float, float]:
        """From the TCP to the left and to the right jaw's face along the closing axis."""
        tcp = T_tcp_now()
        c = np.mean([data.geom_xpos[model.geom(g).id] for g in right], axis=0) - np.mean(
            [data.geom_xpos[model.geom(g).id] for g in left], axis=0
        )
        closing = tcp[:3, 1] if c @ tcp[:3, 1] >= 0 else -tcp[:3, 1]
        return (
            ray_clearance(model, data, tcp[:3, 3], -closing, tcp[:3, 2], _LEFT),
            ray_clearance(model, data, tcp[:3, 3], closing, tcp[:3, 2], _RIGHT),
        )

    def touching() -> float:
        """The nearest distance (m) between a left and a right jaw geom (negative: overlap)."""
        fromto = np.zeros(6)
        return min(
            mujoco.mj_geomDistance(model, data, model.geom(a).id, model.geom(b).id, 0.01, fromto)
            for a in left
            for b in right
        )

    def width() -> float:
        return float(gripper_widths(config, data.qpos[qadr][None], (1,))[0])

    def place_cube(xy: np.ndarray) -> None:
        data.qpos[cube_adr : cube_adr + 3] = (*xy, _TABLE_TOP + 0.5 * cube)
        data.qpos[cube_adr + 3 : cube_adr + 7] = (1.0, 0.0, 0.0, 0.0)
        data.qvel[model.jnt_dofadr[model.joint("cube_joint0").id] :][:6] = 0.0
        mujoco.mj_forward(model, data)

    place_cube(_ASIDE)
    run(steps(SETTLE_S), opened, ABOVE_M)  # in free space, clear of the table
    open_gap, open_width = gap(), width()
    run(steps(SETTLE_S), closed, ABOVE_M)
    # closed jaws touch, or their meshes overlap (a ray that starts inside one misreads): their
    # nearest distance, where that is less
    closed_gap, closed_width = min(gap(), max(0.0, touching())), width()
    run(steps(SETTLE_S), opened, ABOVE_M)
    run(steps(SETTLE_S), opened)  # down to the grasp
    clear = clearance()
    place_cube(T_tcp[:2, 3])
    run(steps(0.1), opened)
    rest = data.qpos[cube_adr : cube_adr + 3].copy()

    close_s, last = CLOSE_S, width()
    dt = steps(SETTLE_DT)
    for k in range(1, int(CLOSE_S / SETTLE_DT) + 1):
        run(dt, closed)
        now = width()
        if k * SETTLE_DT >= 0.2 and abs(now - last) < SETTLED_M:
            close_s = k * SETTLE_DT
            break
        last = now
    held_gap, held_width = gap(), width()
    pushed = data.qpos[cube_adr : cube_adr + 3] - rest
    z0 = float(data.qpos[cube_adr + 2])
    n = steps(LIFT_S)
    for k in range(1, n + 1):
        run(1, closed, LIFT_M * k / n)
    lifted = float(data.qpos[cube_adr + 2]) - z0
    run(steps(HOLD_S), closed, LIFT_M)
    rise = float(data.qpos[cube_adr + 2]) - z0

    reg_lo, reg_hi = config.gripper.width_range
    failures: list[str] = []

    def mm(v: float) -> str:
        return f"{v * 1e3:.1f} mm"

    for label, measured, state, registered in (
        ("fully open", open_gap, open_width, reg_hi),
        ("fully closed", closed_gap, closed_width, reg_lo),
    ):
        if not abs(state - registered) <= GAP_TOL:
            failures.append(
                f"{label}: the state's width from the gripper joints reads {mm(state)}, the "
                f"registered range says {mm(registered)} (tolerance {GAP_TOL * 1e3:g} mm): the "
                "jaws do not reach it"
            )
        if not math.isnan(measured) and not abs(measured - registered) <= GAP_TOL:
            failures.append(
                f"{label}: the jaws are {mm(measured)} apart at the TCP, the registered range says "
                f"{mm(registered)} (tolerance {GAP_TOL * 1e3:g} mm)"
            )
    moved = (
        open_gap - closed_gap
        if not (math.isnan(open_gap) or math.isnan(closed_gap))
        else open_width - closed_width
    )
    if not moved > 2 * GAP_TOL:
        failures.append(
            f"the gripper does not move: commanded open it reads {mm(open_width)}, commanded "
            f"closed {mm(closed_width)}"
        )
    if not math.isnan(held_gap) and not abs(held_gap - held_width) <= GAP_TOL:
        failures.append(
            f"closed on the {cube * 1e3:.0f} mm cube: the jaws are {mm(held_gap)} apart at the TCP, "
            f"the state's width reads {mm(held_width)}"
        )
    if not (rise >= HELD_RISE * LIFT_M and rise >= lifted - SINK_TOL):
        failures.append(
            f"does not hold the {cube * 1e3:.0f} mm cube: lifted {LIFT_M * 1e3:.0f} mm, the cube rose "
            f"{mm(lifted)}, {mm(rise)} after {HOLD_S:g} s held (the state's width on it "
            f"{mm(held_width)})"
        )
    return GripperDrive(
        robot=config.name, gripper=name, kind=gripper_kind(config), registered=(reg_lo, reg_hi),
        open_gap=open_gap, open_width=open_width, closed_gap=closed_gap,
        closed_width=closed_width, cube=cube, held_gap=held_gap, held_width=held_width,
        close_s=close_s, rise=rise, failures=tuple(failures), clearance=clear,
        pushed=(float(pushed[1]), float(-pushed[2])),
    )  # fmt: skip


def format_drives(drives: list[GripperDrive] | tuple[GripperDrive, ...]) -> list[str]:
    """The gripper table of ``xembody robots check``: one row per robot, then the verdicts."""
    from xembody._text import format_table

    def mm(v: float) -> str:
        return "-" if math.isnan(v) else f"{v * 1e3:.1f}"

    rows: list[tuple[str, ...]] = [
        ("robot", "gripper", "registered mm", "open mm (state)", "closed mm (state)", "cube mm",
         "on cube mm (state)", "close s", "lift 50 mm: cube rose mm", "jaws from TCP mm", "result"),
    ]  # fmt: skip
    for d in drives:
        lo, hi = d.registered
        rows.append(
            (
                d.robot, d.kind, f"{lo * 1e3:.1f}-{hi * 1e3:.1f}",
                f"{mm(d.open_gap)} ({mm(d.open_width)})", f"{mm(d.closed_gap)} ({mm(d.closed_width)})",
                f"{d.cube * 1e3:.0f}", f"{mm(d.held_gap)} ({mm(d.held_width)})", f"{d.close_s:.2f}",
                mm(d.rise), f"{mm(d.clearance[0])} / {mm(d.clearance[1])}",
                "PASS" if d.passed else "FAIL",
            )
        )  # fmt: skip
    lines = format_table(rows)
    lines.append(
        f"gripper pass: open and closed within {GAP_TOL * 1e3:g} mm of the registered range and of "
        f"the state's width (where the jaws face each other at the TCP); the {LIFT_M * 1e3:g} mm "
        f"lift raises the cube at least {HELD_RISE * LIFT_M * 1e3:g} mm and it does not sink back"
    )
    return lines
