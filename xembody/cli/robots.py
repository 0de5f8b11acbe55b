"""``xembody robots``: list, show, check and register embodiments."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from functools import partial
from typing import Any

from xembody.cli._common import add_command, add_group, add_no_progress, add_registry, picked


def register(subparsers: Any) -> None:
    sub = add_group(subparsers, "robots", "list, inspect, check and register robots", bare_exit=0)
    p_list = sub.add_parser("list", help="list registered embodiments")
    add_registry(p_list)
    p_list.set_defaults(handler=_list)
    p_show = sub.add_parser("show", help="show one embodiment as a table")
    p_show.add_argument("name")
    add_registry(p_show)
    p_show.set_defaults(handler=_show)
    _add_register_parser(sub)
    _add_check_parser(sub)
    _add_calibrate_parser(sub)
    _add_expert_parser(sub)


def _list(args: argparse.Namespace) -> int:
    from xembody.robots import load_registry

    reg = load_registry(args.registry)
    rows = [("name", "dof", "gripper", "hz", "simulator", "urdf")]
    for name in reg:
        c = reg[name]
        sim = f"{c.simulator.backend}:{c.simulator.robot}" if c.simulator else "-"
        rows.append((name, str(c.dof), c.gripper.type, f"{c.control_hz:g}", sim, c.urdf))
    _print_table(rows)
    return 0


def _show(args: argparse.Namespace) -> int:
    from xembody.robots import load_registry

    c = load_registry(args.registry)[args.name]
    rows = [("field", "value")]
    rows += [("name", c.name), ("urdf", str(c.urdf_path)), ("base_link", c.base_link)]
    rows += [("ee_link", c.ee_link), ("dof", str(c.dof)), ("control_hz", f"{c.control_hz:g}")]
    for j, (lo, hi) in zip(c.joint_names, c.joint_limits, strict=True):
        rows.append((f"joint {j}", f"[{lo:+.4f}, {hi:+.4f}] rad"))
    g = c.gripper
    rows.append(("gripper", f"{g.type}, joints {', '.join(g.joint_names) or '-'}"))
    rows.append(
        ("gripper width", f"{g.width_range[0] * 1000:.1f} .. {g.width_range[1] * 1000:.1f} mm")
    )
    for label, T in (("T_canonical_urdfbase", c.T_canonical_urdfbase), ("T_ee_tcp", c.T_ee_tcp)):
        t = ", ".join(f"{v:+.4f}" for v in T.translation)
        q = ", ".join(f"{v:+.4f}" for v in T.quaternion_xyzw)
        rows.append((label, f"t=({t}) q_xyzw=({q})"))
    ws = "  ".join(
        f"{ax}[{lo:+.2f},{hi:+.2f}]" for ax, (lo, hi) in zip("xyz", c.workspace, strict=True)
    )
    rows.append(("workspace (m)", ws))
    from xembody.robots.config import ACTION_DIMS

    rows.append(
        (
            "action dims",
            " ".join(d if m else f"({d})" for d, m in zip(ACTION_DIMS, c.action_mask, strict=True)),
        )
    )
    if c.simulator:
        rows.append(
            ("simulator", f"{c.simulator.backend}: {c.simulator.robot} + {c.simulator.gripper}")
        )
    _print_table(rows)
    return 0


def _print_table(rows: Sequence[Sequence[str]]) -> None:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for k, row in enumerate(rows):
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip())
        if k == 0:
            print("  ".join("-" * w for w in widths))


# ------------------------------------------------------------------ robots register
def _add_register_parser(sub: Any) -> None:
    p = add_command(
        sub,
        "register",
        "validate a URDF and add the robot to a user registry",
        """Validate a URDF arm (chain, joint limits, DoF, reach) and add it to the user registry
        given by --registry or $XEMBODY_REGISTRY (one of them is required; the built-in registry
        is written only when --registry names it). Without --workspace the workspace is estimated
        from the reach R: x 0.2R..0.7R, y -0.4R..0.4R, z 0..0.58R.""",
    )
    p.add_argument("name", help="registry key: lowercase letters, digits, '_'")
    p.add_argument("--urdf", required=True, help="URDF file of the arm")
    p.add_argument("--ee-link", required=True, help="end-effector link (the TCP hangs off it)")
    p.add_argument("--base-link", help="base link (default: the root link above --ee-link)")
    p.add_argument(
        "--gripper-width",
        nargs=2,
        metavar=("MIN", "MAX"),
        help="finger gap range in metres (0 0: no gripper); required unless --simulate: then "
        "measured at the TCP for the URDF's own gripper (a given range must agree with it), or "
        "the attached gripper's",
    )
    p.add_argument(
        "--simulate",
        action="store_true",
        help="also make it a simulated robot (backend mujoco_urdf: the URDF compiled by MuJoCo "
        "into a robosuite arm); written only if 'xembody robots check' passes",
    )
    p.add_argument(
        "--gripper",
        choices=("auto", "parallel", "urdf"),
        default="auto",
        help="with --simulate: 'parallel' attaches robosuite's PandaGripper at --ee-link, 'urdf' "
        "drives the URDF's own --gripper-joints; auto: urdf if --gripper-joints are given",
    )
    p.add_argument("--gripper-joints", nargs="+", default=[], metavar="J", help="gripper joints")
    p.add_argument(
        "--gripper-qpos",
        nargs=2,
        metavar=("CLOSED", "OPEN"),
        help="position of the first gripper joint when closed / open (default: from its limits, "
        "the one nearer zero is closed)",
    )
    p.add_argument("--control-hz", default="20", help="control rate in Hz (default 20)")
    p.add_argument(
        "--workspace",
        nargs=6,
        metavar=("XMIN", "XMAX", "YMIN", "YMAX", "ZMIN", "ZMAX"),
        help="workspace box in the canonical base frame, metres",
    )
    p.add_argument(
        "--base-transform",
        nargs=7,
        metavar=("X", "Y", "Z", "QX", "QY", "QZ", "QW"),
        help="T_canonical_urdfbase: the URDF base link's pose in the canonical base frame",
    )
    p.add_argument(
        "--tcp-offset",
        nargs="+",
        metavar="V",
        help="T_ee_tcp: X Y Z [QX QY QZ QW], the TCP's pose in the end-effector link frame",
    )
    add_registry(p)
    p.add_argument("--description", default="", help="one-line description")
    p.set_defaults(handler=_register)


def _numbers(flag: str, values: Sequence[str]) -> list[float]:
    from xembody.errors import UsageError

    out = []
    for text in values:
        try:
            v = float(text)
        except ValueError:
            raise UsageError(f"{flag}: expected a number, found {text!r}") from None
        if not math.isfinite(v):
            raise UsageError(f"{flag}: expected a finite number, found {text!r}")
        out.append(v)
    return out


def _transform(flag: str, values: Sequence[str]) -> Any:
    from xembody.errors import ConfigError, UsageError
    from xembody.robots.transforms import Transform

    v = _numbers(flag, values)
    if len(v) not in (3, 7):
        raise UsageError(f"{flag}: expected X Y Z [QX QY QZ QW] (3 or 7 numbers), found {len(v)}")
    q = v[3:] if len(v) == 7 else [0.0, 0.0, 0.0, 1.0]
    norm = math.sqrt(sum(c * c for c in q))
    if abs(norm - 1.0) > 1e-3:
        raise UsageError(f"{flag}: quaternion QX QY QZ QW must have unit norm, found {norm:.6g}")
    try:
        return Transform(tuple(v[:3]), tuple(c / norm for c in q))  # type: ignore[arg-type]
    except ConfigError as exc:
        raise UsageError(f"{flag}: {exc}") from None


def _register(args: argparse.Namespace) -> int:
    from xembody.errors import UsageError
    from xembody.robots.transforms import IDENTITY

    width = None
    if args.gripper_width is None and not args.simulate:
        raise UsageError(
            "--gripper-width: required (MIN MAX in metres) unless --simulate measures it (own "
            "gripper) or takes the attached gripper's"
        )
    if args.gripper_width is not None:
        lo, hi = _numbers("--gripper-width", args.gripper_width)
        if lo < 0 or hi < 0:
            raise UsageError(f"--gripper-width: widths must be >= 0 m, found {lo:g} {hi:g}")
        if lo > hi:
            raise UsageError(f"--gripper-width: MIN {lo:g} is greater than MAX {hi:g}")
        width = (lo, hi)
    (hz,) = _numbers("--control-hz", [args.control_hz])
    if hz <= 0:
        raise UsageError(f"--control-hz: expected a positive rate in Hz, found {args.control_hz}")
    workspace = None
    if args.workspace is not None:
        w = _numbers("--workspace", args.workspace)
        workspace = [(w[0], w[1]), (w[2], w[3]), (w[4], w[5])]
        for axis, (a, b) in zip("xyz", workspace, strict=True):
            if a >= b:
                raise UsageError(
                    f"--workspace: {axis.upper()}MIN {a:g} must be less than {axis.upper()}MAX {b:g}"
                )
    qpos = None
    if args.gripper_qpos is not None:
        closed, opened = _numbers("--gripper-qpos", args.gripper_qpos)
        qpos = (closed, opened)
    base = (
        IDENTITY
        if args.base_transform is None
        else _transform("--base-transform", args.base_transform)
    )
    tcp = IDENTITY if args.tcp_offset is None else _transform("--tcp-offset", args.tcp_offset)
    if args.simulate:
        from xembody.sim.register import register_simulated_robot

        register: Any = partial(register_simulated_robot, gripper=args.gripper)
    else:
        from xembody.robots.register import register_robot

        register = register_robot
    result = register(
        args.name,
        gripper_width=width,
        gripper_qpos=qpos,
        control_hz=hz,
        workspace=workspace,
        base_transform=base,
        tcp_offset=tcp,
        **picked(args, "urdf", "ee_link", "base_link", "gripper_joints", "registry",
                 "description"),
    )  # fmt: skip
    print("\n".join(result.summary_lines()))
    return 0


def _add_check_parser(sub: Any) -> None:
    p = add_command(
        sub,
        "check",
        "check URDF kinematics against the simulator (FK vs grip site, TCP axes)",
        """Compare URDF forward kinematics with the robosuite grip site over random joint
        configurations within the limits; pass at <= 0.5 mm and <= 0.05 deg. Exit 1 if any robot
        fails.""",
    )
    p.add_argument("name", nargs="?", help="embodiment to check")
    p.add_argument("--all", action="store_true", help="check every robosuite embodiment")
    p.add_argument("--samples", type=int, default=200, help="random configurations (default 200)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    add_registry(p)
    p.set_defaults(handler=_check)


def _check(args: argparse.Namespace) -> int:
    from xembody.errors import UsageError
    from xembody.robots import load_registry

    if (args.name is None) == (not args.all):
        raise UsageError("robots check: give one robot NAME or --all (not both)")
    if args.samples < 1:
        raise UsageError(f"robots check: --samples must be >= 1, found {args.samples}")
    reg = load_registry(args.registry)
    if args.all:
        configs = [
            reg[n]
            for b in ("robosuite", "gymnasium_robotics", "mujoco_urdf")
            for n in reg.simulated(b)
        ]
        if not configs:
            raise UsageError("robots check --all: no embodiment with a robosuite simulator")
    else:
        configs = [reg[args.name]]
    from xembody.sim.check import check_robots

    report = check_robots(configs, samples=args.samples, seed=args.seed)
    print(report.table())
    return 0 if report.passed else 1


def _add_calibrate_parser(sub: Any) -> None:
    p = add_command(
        sub,
        "calibrate",
        "measure how far one common action moves a simulated robot (per axis)",
        """Command each motion axis for 10 steps from a fixed pose and compare the achieved TCP
        motion with the commanded one; exit 1 if any axis is off by more than the tolerance or
        the orientation drifts.""",
    )
    p.add_argument("name", nargs="?", help="registered robot (omit with --all)")
    p.add_argument("--all", action="store_true", help="every simulated robot")
    p.add_argument("--tolerance", type=float, default=10.0, help="allowed error in %% (10)")
    p.add_argument(
        "--task",
        default="Lift",
        help="the task whose workspace the moves start in (its calibration_position; LiftNear "
        "for arms that do not reach Lift's)",
    )
    add_registry(p)
    p.set_defaults(handler=_calibrate)


def _calibrate(args: argparse.Namespace) -> int:
    from xembody.errors import UsageError

    if bool(args.name) == bool(args.all):
        raise UsageError("robots calibrate: give one robot NAME or --all, not both or neither")
    if not (math.isfinite(args.tolerance) and args.tolerance > 0):
        raise UsageError(
            f"robots calibrate: --tolerance must be a positive percentage, found {args.tolerance:g}"
        )
    from xembody.envs import BUILTIN_SIM_ROBOTS
    from xembody.envs.calibration import calibrate, format_reports
    from xembody.envs.robots import resolve_robot
    from xembody.robots import load_registry

    if args.all:
        reg = load_registry(args.registry)
        names = [
            n
            for n in reg
            if getattr(reg[n].simulator, "backend", None) in ("robosuite", "mujoco_urdf")
        ]
        names += [n for n in BUILTIN_SIM_ROBOTS if n not in names]
    else:
        names = [resolve_robot(args.name, args.registry).name]
    from xembody.tasks import get_task

    get_task(args.task)  # unknown task: one line naming the known ones
    reports = [
        calibrate(n, tolerance_pct=args.tolerance, registry=args.registry, task=args.task)
        for n in names
    ]
    reference = []
    if not args.all and names[0] not in BUILTIN_SIM_ROBOTS:  # the built-in Panda's gripper beside
        from xembody.envs.calibration import calibrate_gripper_row
        from xembody.envs.env import XEmbodyEnv

        env = XEmbodyEnv(args.task, "panda", obs_mode="lowdim")
        try:
            reference.append(calibrate_gripper_row(env))
        finally:
            env.close()
    print(format_reports(reports, reference))
    return 0 if all(r.passed for r in reports) else 1


def _add_expert_parser(sub: Any) -> None:
    p = add_command(
        sub,
        "expert",
        "success rate of the scripted experts, robot x task, over seeded episodes",
        """Run each task's scripted expert on each robot over the episodes seeded 0..SEEDS-1
        (lowdim observations) and print the percent that reach success within the task's
        horizon, one row per robot and one column per task. The perturbation options change the
        expert's grasp to show how tolerant a gripper is of it (docs/add-task.md).""",
    )
    p.add_argument("--seeds", type=int, default=50, help="episodes per cell, seeds 0..N-1 (50)")
    p.add_argument(
        "--task", default=None, help="task, or comma-separated tasks (default: every task)"
    )
    p.add_argument(
        "--robots", default=None, help="comma-separated robots (default: the built-in simulated)"
    )
    p.add_argument(
        "--failure-fraction", type=float, default=0.0, help="expert failure fraction (0)"
    )
    p.add_argument("--workers", type=int, default=1, help="processes, one simulator each (1)")
    p.add_argument(
        "--lift-after",
        type=int,
        metavar="K",
        help="lift exactly K closing steps after the close command (default: when the fingers "
        "settle)",
    )
    p.add_argument(
        "--lift-speed", type=float, metavar="S", help="lift speed, scaled units per step"
    )
    p.add_argument(
        "--settled-mm",
        type=float,
        metavar="M",
        help="the fingers count as settled at a width change under M mm per step",
    )
    p.add_argument(
        "--yaw-offset", type=float, default=0.0, metavar="DEG", help="grasp DEG off the face"
    )
    p.add_argument(
        "--aim-offset",
        type=float,
        default=0.0,
        metavar="MM",
        help="aim the TCP MM off the object's centre along the closing axis (the TCP's y)",
    )
    add_registry(p)
    add_no_progress(p)
    p.set_defaults(handler=_expert)


def _expert(args: argparse.Namespace) -> int:
    from xembody.errors import UsageError

    for flag, value in (("--seeds", args.seeds), ("--workers", args.workers)):
        if value < 1:
            raise UsageError(f"{flag}: expected an integer >= 1, found {value}")
    if not 0.0 <= args.failure_fraction <= 1.0:
        raise UsageError(
            f"--failure-fraction: expected a value in [0, 1], found {args.failure_fraction:g}"
        )
    from xembody.envs import BUILTIN_SIM_ROBOTS, get_task
    from xembody.envs.expert_success import Perturbation, expert_success, format_table
    from xembody.envs.experts import EXPERTS
    from xembody.robots import load_registry

    tasks = [t.strip() for t in (args.task or ",".join(EXPERTS)).split(",") if t.strip()]
    robots = [
        r.strip() for r in (args.robots or ",".join(BUILTIN_SIM_ROBOTS)).split(",") if r.strip()
    ]
    registry = load_registry(args.registry)
    for r in robots:
        registry[r]  # unknown robot: one line naming the close ones
    for t in tasks:
        if get_task(t).name not in EXPERTS:
            raise UsageError(
                f"--task: {t!r} has no scripted expert (tasks with one: {', '.join(EXPERTS)})"
            )
    perturbation = Perturbation(
        args.lift_after, args.lift_speed, args.settled_mm, args.yaw_offset, args.aim_offset
    )
    cells = expert_success(
        tasks, robots, seeds=args.seeds, failure_fraction=args.failure_fraction,
        perturbation=perturbation, workers=args.workers, progress=not args.no_progress,
    )  # fmt: skip
    print(format_table(cells, args.failure_fraction, perturbation))
    return 0
