"""``xembody card``: edit an embodiment card (embodiment.json)."""

from __future__ import annotations

import argparse
from typing import Any

from xembody.cli._common import add_command, add_group


def register(subparsers: Any) -> None:
    sub = add_group(subparsers, "card", "edit an embodiment card (embodiment.json)")
    p = add_command(
        sub,
        "set",
        "set card fields by their dotted names (what the audit could not tell)",
        """Write each FIELD=VALUE into the card (VALUE as JSON, else as a string; 'identity'
        for the identity transform), drop the blocks derived from the conventions (oxe, layout;
        written again from them) and write the card back only if it validates, e.g. xembody card
        set card.json conventions.state.base=identity
        'conventions.action.gripper.polarity="closed_high"' (docs/interchange.md).""",
    )
    p.add_argument("card", help="embodiment card (embodiment.json)")
    p.add_argument("assignments", nargs="+", metavar="FIELD=VALUE")
    p.set_defaults(handler=_set)


def _set(args: argparse.Namespace) -> int:
    from xembody.normalize.card.edit import set_fields

    print(f"wrote {set_fields(args.card, args.assignments)}")
    return 0
