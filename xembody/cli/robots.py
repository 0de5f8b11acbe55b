"""``xembody robots``: list, show, check and register embodiments."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("robots", help="list, inspect, check and register robots")
    sub = parser.add_subparsers(dest="robots_command", metavar="ACTION")
    p_list = sub.add_parser("list", help="list registered embodiments")
    p_list.add_argument("--registry", help="user registry file (default: $XEMBODY_REGISTRY)")
    p_list.set_defaults(handler=_list)
    p_show = sub.add_parser("show", help="show one embodiment as a table")
    p_show.add_argument("name")
    p_show.add_argument("--registry", help="user registry file (default: $XEMBODY_REGISTRY)")
    p_show.set_defaults(handler=_show)
    parser.set_defaults(handler=lambda args: parser.print_help() or 0)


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
