"""Calibration of the common action on a simulated robot: does one command move every arm alike?

From a fixed start pose in the task's workspace (TCP pointing down at the task's
:attr:`~xembody.tasks.TaskSpec.calibration_position`, the canonical base frame; Lift: 16 cm
above the table's centre line), each of the six motion axes gets a constant command for ``steps`` steps,
then ``settle`` steps of zero command. The achieved TCP motion (URDF FK of the joint state) is
compared with the commanded one:

- translation rows: commanded metres, achieved metres along the axis (after settling, and at the
  last commanded step), error %, off-axis drift (mm) and rotation drift (deg);
- rotation rows: commanded degrees, achieved degrees about the axis, error %, position drift of the
  TCP (mm) and rotation drift about the other axes (deg).

The moves are made in free space: the task's objects are moved 5 m aside after every reset (on
LiftLow, whose calibration pose is 2 cm above the cube's top, a +x move drove SO-101's jaw into
the cube and read as 12 deg of rotation drift).

A move that brings an arm joint within :data:`LIMIT_MARGIN_RAD` of its range's end measures the
range, not the tracking: the axis is then measured in the opposite direction, and the row says
which joint stopped the first one (``limits``). z1 with its own jaw pitches +24 deg of the
commanded +28.6 at the LiftNear calibration pose before ``joint4`` reaches its upper limit. An
axis stopped both ways fails.

The gripper is measured too (:class:`GripperRow`, :func:`calibrate_gripper_row`), in free space at
the start pose: the command -> gap table the servo uses (:mod:`xembody.envs.gripper_control`), the
gap the common "open" (opening 1.0) and "closed" commands reach, and how many control steps
closing and opening take until the width stays within :data:`SETTLED_M` of where it ends.

An axis the robot's registry entry masks (``action_mask``: a motion the arm cannot make, SO-101's
``droll``) is not commanded and has no row. A final row holds zero command for ``hold_steps``
steps and reports the drift. A robot passes when
every axis is within ``tolerance`` (10 %) and every rotation drift at zero rotation command is
below ``max_rot_drift_deg`` (1 deg).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from xembody._text import format_table
from xembody.errors import ConfigError
from xembody.normalize.rotations import matrix_to_rotvec, rotation_angle
from xembody.normalize.scaling import ROTATION_BOUND_RAD, TRANSLATION_BOUND_M

AXES: tuple[str, ...] = ("x", "y", "z", "roll", "pitch", "yaw")
#: A joint this near (rad or m) an end of its range during a move has reached its limit.
LIMIT_MARGIN_RAD = 0.01
#: How far (m, along the world's y) the task's objects are moved out of the way.
OBJECTS_ASIDE_M = 5.0


@dataclass(frozen=True)
class CalibrationRow:
    """One axis of one robot (units: m for x/y/z, deg for roll/pitch/yaw)."""

    robot: str
    axis: str
    commanded: float
    achieved: float
    achieved_at_last_step: float
    off_axis_mm: float
    rot_drift_deg: float
    #: the joint limits that stopped a move, e.g. ``("+pitch: joint4 upper",)``; a stopped ``+``
    #: move is measured again with the opposite command (``commanded < 0``)
    limits: tuple[str, ...] = ()

    @property
    def stopped(self) -> bool:
        """Both directions ran into a joint limit: no tracking measurement."""
        return len(self.limits) == 2

    @property
    def error_pct(self) -> float:
        return 100.0 * (self.achieved / self.commanded - 1.0) if self.commanded else 0.0

    @property
    def lag_pct(self) -> float:
        return (
            100.0 * (self.achieved_at_last_step / self.commanded - 1.0) if self.commanded else 0.0
        )


#: The width has settled when it changes by less than this (m) in one control step.
SETTLED_M = 0.0005
#: Command fractions (0 = open, 1 = closed) whose free-space gap :class:`GripperRow` shows.
GRIPPER_FRACTIONS: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)


@dataclass(frozen=True)
class GripperRow:
    """The gripper of one robot in free space (widths in m, times in control steps).

    ``table``: the free-space gap at :data:`GRIPPER_FRACTIONS` of the command from open to closed;
    ``opened`` / ``closed``: the gap the common opening 1.0 / 0.0 holds it at; ``close_steps`` /
    ``open_steps``: control steps from the command to the settled width."""

    robot: str
    gripper: str
    table: tuple[float, ...]
    opened: float
    closed: float
    close_steps: int
    open_steps: int


@dataclass(frozen=True)
class CalibrationReport:
    """All rows of one robot and the pass/fail verdict."""

    robot: str
    rows: tuple[CalibrationRow, ...]
    hold_pos_drift_mm: float
    hold_rot_drift_deg: float
    hold_steps: int
    tolerance_pct: float
    max_rot_drift_deg: float
    gripper: GripperRow | None = None

    @property
    def failures(self) -> list[str]:
        out = []
        stopped: dict[str, list[str]] = {}  # the joints' limits -> the axes they stopped both ways
        for r in self.rows:
            if r.stopped:
                where = sorted({limit.split(": ", 1)[1] for limit in r.limits})
                stopped.setdefault(" and ".join(where), []).append(r.axis)
                continue
            if abs(r.error_pct) > self.tolerance_pct:
                out.append(f"{r.axis}: error {r.error_pct:+.1f}% > {self.tolerance_pct:g}%")
            if r.axis in ("x", "y", "z") and r.rot_drift_deg > self.max_rot_drift_deg:
                out.append(f"{r.axis}: rotation drift {r.rot_drift_deg:.2f} deg")
        for limit, names in stopped.items():
            out.append(f"{', '.join(names)}: both directions stopped at the {limit} limit")
        if self.hold_rot_drift_deg > self.max_rot_drift_deg:
            out.append(f"hold: rotation drift {self.hold_rot_drift_deg:.3f} deg")
        return out

    @property
    def passed(self) -> bool:
        return not self.failures


def _move_to(env: Any, goal_p: np.ndarray, R_goal: np.ndarray, max_steps: int = 80) -> None:
    """Drive the TCP of ``env`` to ``goal_p`` / ``R_goal`` (canonical frame), then hold 10 steps."""
    from xembody.normalize.actions import encode_rotation_delta

    for _ in range(max_steps):
        T = env.fk_T_canonical_tcp()
        err = goal_p - T[:3, 3]
        rot = encode_rotation_delta(R_goal @ T[:3, :3].T, "rpy")
        a = np.zeros(7, dtype=np.float32)
        a[:3] = np.clip(err / TRANSLATION_BOUND_M * 0.3, -0.3, 0.3)
        a[3:6] = np.clip(rot / ROTATION_BOUND_RAD * 0.5, -0.1, 0.1)
        a[6] = 1.0
        if np.linalg.norm(err) < 0.003 and np.degrees(np.linalg.norm(rot)) < 1.0:
            break
        env.step(a)
    hold = np.array([0, 0, 0, 0, 0, 0, 1], dtype=np.float32)
    for _ in range(10):
        env.step(hold)


def _start(env: Any, start_p: np.ndarray, R_start: np.ndarray) -> None:
    """Reset ``env`` (seed 0), move the task's objects out of the way, drive to the start pose."""
    import mujoco

    env.reset(seed=0)
    m, d = env.model, env.data
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            d.qpos[m.jnt_qposadr[j] + 1] += OBJECTS_ASIDE_M
    mujoco.mj_forward(m, d)
    _move_to(env, start_p, R_start)


def _move(
    env: Any, i: int, command: float, steps: int, settle: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """Command ``command`` on axis ``i`` for ``steps`` steps, then hold ``settle``: the TCP pose
    before, at the last commanded step and after, and the joint whose limit the arm reached
    (``"joint4 upper"``; ``""``: none)."""
    hold = np.array([0, 0, 0, 0, 0, 0, 1], dtype=np.float32)
    a = hold.copy()
    a[i] = command
    lo, hi = env.joint_limits()
    config = env.robot.config
    names = config.joint_names if config is not None else [f"joint {k + 1}" for k in range(env.dof)]
    reached = ""

    def check() -> None:
        nonlocal reached
        q = env.joint_state()
        low, high = q - lo < LIMIT_MARGIN_RAD, hi - q < LIMIT_MARGIN_RAD
        stopped = np.flatnonzero(low | high)
        if not reached and len(stopped):
            k = int(stopped[0])
            reached = f"{names[k]} {'lower' if low[k] else 'upper'}"

    T0 = env.fk_T_canonical_tcp()
    for _ in range(steps):
        env.step(a)
        check()
    T_last = env.fk_T_canonical_tcp()
    for _ in range(settle):
        env.step(hold)
        check()
    return T0, T_last, env.fk_T_canonical_tcp(), reached


def _row(
    robot: str, i: int, command: float, steps: int,
    T0: np.ndarray, T_last: np.ndarray, T1: np.ndarray, limits: tuple[str, ...],
) -> CalibrationRow:  # fmt: skip
    """The :class:`CalibrationRow` of a move on axis ``i`` (see :func:`_move`)."""
    if i < 3:
        cmd = command * TRANSLATION_BOUND_M * steps
        d, d_last = T1[:3, 3] - T0[:3, 3], T_last[:3, 3] - T0[:3, 3]
        return CalibrationRow(
            robot, AXES[i], cmd, float(d[i]), float(d_last[i]),
            1000.0 * float(np.linalg.norm(np.delete(d, i))),
            float(np.degrees(rotation_angle(T1[:3, :3] @ T0[:3, :3].T))), limits,
        )  # fmt: skip
    j = i - 3
    cmd = float(np.degrees(command * ROTATION_BOUND_RAD * steps))
    rv = np.degrees(matrix_to_rotvec(T1[:3, :3] @ T0[:3, :3].T))
    rv_last = np.degrees(matrix_to_rotvec(T_last[:3, :3] @ T0[:3, :3].T))
    return CalibrationRow(
        robot, AXES[i], cmd, float(rv[j]), float(rv_last[j]),
        1000.0 * float(np.linalg.norm(T1[:3, 3] - T0[:3, 3])),
        float(np.linalg.norm(np.delete(rv, j))), limits,
    )  # fmt: skip


def calibrate_gripper_row(env: Any, max_steps: int = 30) -> GripperRow:
    """The :class:`GripperRow` of ``env``'s gripper, measured at its task's calibration pose with
    the objects aside (the arm holds still)."""
    from xembody.envs.experts import down_rotation

    T = env.fk_T_canonical_tcp()
    _start(
        env,
        np.array(env.task.calibration_position),
        down_rotation(float(np.arctan2(T[1, 1], T[0, 1]))),
    )
    cal = env.servo.calibration

    def settle(opening: float) -> tuple[float, int]:
        """The width ``max_steps`` steps after commanding ``opening``, and the steps it took to
        come within :data:`SETTLED_M` of it for good."""
        a = np.array([0, 0, 0, 0, 0, 0, opening], dtype=np.float32)
        widths = []
        for _ in range(max_steps):
            env.step(a)
            widths.append(env.gripper_width())
        away = np.flatnonzero(np.abs(np.array(widths) - widths[-1]) >= SETTLED_M)
        return widths[-1], int(away[-1]) + 2 if len(away) else 1

    opened, _ = settle(1.0)
    closed, close_steps = settle(0.0)
    _, open_steps = settle(1.0)
    return GripperRow(
        robot=env.robot.name,
        gripper=str(env.robot.robosuite_gripper),
        table=tuple(float(np.interp(f, cal.t, cal.gap)) for f in GRIPPER_FRACTIONS),
        opened=opened,
        closed=closed,
        close_steps=close_steps,
        open_steps=open_steps,
    )


def calibrate(
    robot: str,
    *,
    translation_cmd: float = 0.2,
    rotation_cmd: float = 0.1,
    steps: int = 10,
    settle: int = 10,
    hold_steps: int = 100,
    tolerance_pct: float = 10.0,
    max_rot_drift_deg: float = 1.0,
    axes: Sequence[str] = AXES,
    env: Any = None,
    registry: str | None = None,
    task: str = "Lift",
) -> CalibrationReport:
    """Measure the common-action calibration of ``robot`` (see the module docstring).

    ``axes`` picks a subset of :data:`AXES`; ``env`` reuses an existing ``XEmbodyEnv`` (of
    ``task``, whose ``calibration_position`` is the start).
    """
    bad = [a for a in axes if a not in AXES]
    if bad:
        raise ConfigError(f"axes: expected names from {list(AXES)}, found {bad}")
    from xembody.envs.env import XEmbodyEnv
    from xembody.envs.experts import down_rotation

    own = env is None
    env = env or XEmbodyEnv(task, robot, obs_mode="lowdim", registry=registry)
    config = env.robot.config
    if config is not None:  # a masked axis is a motion the arm cannot make
        axes = [a for a in axes if config.action_mask[AXES.index(a)]]
    try:
        env.reset(seed=0)
        T = env.fk_T_canonical_tcp()
        current = float(np.arctan2(T[1, 1], T[0, 1]))
        R_start = down_rotation(current)
        start_p = np.array(env.task.calibration_position)
        hold = np.array([0, 0, 0, 0, 0, 0, 1], dtype=np.float32)
        rows: list[CalibrationRow] = []
        for i, axis in enumerate(AXES):
            if axis not in axes:
                continue
            cmd = translation_cmd if i < 3 else rotation_cmd
            limits: list[str] = []
            for sign in (1.0, -1.0):
                _start(env, start_p, R_start)
                T0, T_last, T1, joint = _move(env, i, sign * cmd, steps, settle)
                if not joint:
                    break
                limits.append(f"{'+-'[sign < 0]}{axis}: {joint}")
            rows.append(_row(env.robot.name, i, sign * cmd, steps, T0, T_last, T1, tuple(limits)))
        _start(env, start_p, R_start)
        T0 = env.fk_T_canonical_tcp()
        for _ in range(hold_steps):
            env.step(hold)
        T1 = env.fk_T_canonical_tcp()
        gripper = (
            calibrate_gripper_row(env)
            if env.robot.config is None or (env.robot.config.gripper.type != "none")
            else None
        )
        return CalibrationReport(
            robot=env.robot.name,
            rows=tuple(rows),
            hold_pos_drift_mm=1000.0 * float(np.linalg.norm(T1[:3, 3] - T0[:3, 3])),
            hold_rot_drift_deg=float(np.degrees(rotation_angle(T1[:3, :3] @ T0[:3, :3].T))),
            hold_steps=hold_steps,
            tolerance_pct=tolerance_pct,
            max_rot_drift_deg=max_rot_drift_deg,
            gripper=gripper,
        )
    finally:
        if own:
            env.close()


def format_reports(
    reports: Sequence[CalibrationReport], reference: Sequence[GripperRow] = ()
) -> str:
    """The calibration table: one line per robot and axis, then one verdict line per robot; then
    the grippers' table, with the ``reference`` grippers' rows (the built-ins') beside them."""
    head = (
        "robot",
        "axis",
        "commanded",
        "achieved",
        "error",
        "at last step",
        "off-axis",
        "rot drift",
    )
    lines = [head]
    for rep in reports:
        for r in rep.rows:
            unit, k = ("m", 1.0) if r.axis in ("x", "y", "z") else ("deg", 1.0)
            lines.append(
                (
                    rep.robot,
                    r.axis,
                    f"{r.commanded * k:+.4f} {unit}"
                    if unit == "m"
                    else f"{r.commanded:+.2f} {unit}",
                    f"{r.achieved:+.4f} {unit}" if unit == "m" else f"{r.achieved:+.2f} {unit}",
                    f"{r.error_pct:+.1f}%",
                    f"{r.lag_pct:+.1f}%",
                    f"{r.off_axis_mm:.1f} mm",
                    f"{r.rot_drift_deg:.2f} deg",
                )
            )
        lines.append(
            (
                rep.robot,
                f"hold {rep.hold_steps}",
                "0",
                "-",
                "-",
                "-",
                f"{rep.hold_pos_drift_mm:.2f} mm",
                f"{rep.hold_rot_drift_deg:.3f} deg",
            )
        )
    out = format_table(lines)
    for rep in reports:
        for r in rep.rows:
            if r.limits and not r.stopped:
                out.append(
                    f"{rep.robot}: {r.limits[0]} limit reached; {r.axis} measured the other way"
                )
        verdict = "PASS" if rep.passed else "FAIL: " + "; ".join(rep.failures)
        out.append(f"{rep.robot}: {verdict}")
    rows = [r.gripper for r in reports if r.gripper is not None]
    rows += [r for r in reference if r.robot not in {row.robot for row in rows}]
    if rows:
        out += ["", *format_gripper_rows(rows)]
    return "\n".join(out)


def format_gripper_rows(rows: Sequence[GripperRow]) -> list[str]:
    """The gripper table: the free-space command -> gap table, the common open and closed gaps and
    how long closing and opening take, one line per robot."""
    head = (
        "robot",
        "gripper",
        "command 0 / .25 / .5 / .75 / 1 -> gap mm",
        "open mm",
        "closed mm",
        "close steps",
        "open steps",
    )
    lines = [head]
    for r in rows:
        lines.append(
            (
                r.robot,
                r.gripper,
                " / ".join(f"{g * 1e3:.1f}" for g in r.table),
                f"{r.opened * 1e3:.1f}",
                f"{r.closed * 1e3:.1f}",
                str(r.close_steps),
                str(r.open_steps),
            )
        )
    out = format_table(lines)
    out.append(
        "gripper: free space at the calibration pose; command 0 = fully open, 1 = fully closed; "
        "opening 1.0 asks for 80 mm (or the widest); steps: control steps until the width stays "
        f"within {SETTLED_M * 1e3:g} mm of where it ends"
    )
    return out
