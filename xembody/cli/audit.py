"""``xembody audit``: name the conventions of a dataset xembody did not write."""

from __future__ import annotations

import argparse
from typing import Any

from xembody.cli._common import add_command, add_layout, add_no_progress, add_registry, picked


def register(subparsers: Any) -> None:
    parser = add_command(
        subparsers,
        "audit",
        "infer the conventions of a dataset (action kind, lag, units, rotations, gripper)",
        """Read a TFDS/RLDS builder directory, a LeRobot v3 dataset or recordings, and infer
        each convention by hypothesis testing: the action kind, its lag, translation units or
        scaling, the state's and the action's rotation representation, units and delta frame,
        the gripper's column, polarity, range and mode, the rate, and with joints and --robot
        the base and TCP frames against forward kinematics. Prints one line per convention
        (answer, confidence, the residual of the winner and of the runner-up) and says which
        ones the data cannot tell and why (docs/audit.md).""",
    )
    parser.add_argument("source", metavar="SOURCE", help="dataset directory or recording file")
    parser.add_argument("--robot", help="registered robot whose FK the joints are checked against")
    parser.add_argument("--state-key", help="end-effector state field(s), comma-separated")
    parser.add_argument("--action-key", help="action field(s), comma-separated")
    parser.add_argument("--joints-key", help="joint position field")
    parser.add_argument("--timestamp-key", help="timestamp field (seconds)")
    add_layout(parser, "source layout (default: detected)")
    parser.add_argument("--json", metavar="FILE", help="also write the findings as JSON")
    parser.add_argument(
        "--card", metavar="FILE", help="also write an embodiment card (embodiment.json format)"
    )
    add_registry(parser)
    add_no_progress(parser)
    parser.set_defaults(handler=_audit)


def _audit(args: argparse.Namespace) -> int:
    from xembody.interchange.audit import audit

    result = audit(
        args.source,
        **picked(args, "robot", "registry", "state_key", "action_key", "joints_key",
                 "timestamp_key", "layout", progress=not args.no_progress),
    )  # fmt: skip
    for line in result.lines():
        print(line)
    if args.json:
        print(f"findings: {result.write_json(args.json)}")
    if args.card:
        from xembody.normalize.card import write_card

        config = None
        if args.robot:
            from xembody.robots.registry import load_registry

            config = load_registry(args.registry)[args.robot]
        path = write_card(result.card(robot=config), args.card)
        print(f"card: {path}")
    return 0
