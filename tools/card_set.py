"""Set fields of an embodiment card by their dotted names: the hand correction, as a command.

``xembody audit --card`` leaves undetermined what the data cannot tell (an end-effector-only
dataset's frames, a gripper's polarity without gripper joints); the person who knows the dataset
states it in the card. This writes each ``FIELD=VALUE`` (VALUE as JSON, else as a string) into
the card, drops the blocks derived from the conventions (``oxe``, ``layout``: ``write_card``
writes them again), and writes the card back only if it validates::

    python tools/card_set.py card.json conventions.state.base=identity \\
        'conventions.action.gripper.polarity="closed_high"' keys.object_state=object_state

``identity`` stands for the identity transform.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

IDENTITY = {"translation": [0.0, 0.0, 0.0], "quaternion_xyzw": [0.0, 0.0, 0.0, 1.0]}


def _value(text: str) -> Any:
    if text == "identity":
        return IDENTITY
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def set_fields(path: Path, assignments: list[str]) -> Path:
    """Apply ``FIELD=VALUE`` assignments to the card at ``path`` (module docstring)."""
    from xembody.errors import ConfigError
    from xembody.normalize.card import card_from_dict, write_card

    document = json.loads(path.read_text(encoding="utf-8"))
    for assignment in assignments:
        name, sep, text = assignment.partition("=")
        if not sep or not name:
            raise ConfigError(f"{assignment!r}: expected FIELD=VALUE")
        node = document
        keys = name.split(".")
        for key in keys[:-1]:
            if not isinstance(node, dict) or key not in node:
                raise ConfigError(f"{path}, field {name!r}: no {key!r} in the card")
            node = node[key]
        if not isinstance(node, dict):
            raise ConfigError(f"{path}, field {name!r}: {'.'.join(keys[:-1])!r} is not an object")
        node[keys[-1]] = _value(text)
    document.pop("oxe", None)
    document.pop("layout", None)
    return write_card(card_from_dict(document, str(path)), path)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("card", type=Path, help="embodiment card (embodiment.json)")
    parser.add_argument("assignments", nargs="+", metavar="FIELD=VALUE")
    args = parser.parse_args()
    from xembody.errors import XEmbodyError

    try:
        print(f"wrote {set_fields(args.card, args.assignments)}")
    except XEmbodyError as exc:
        print(f"error: {' '.join(str(exc).split())}")
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
