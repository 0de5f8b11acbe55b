"""Set fields of an embodiment card by their dotted names: the hand correction
(``xembody card set``).

``xembody audit --card`` leaves undetermined what the data cannot tell (an end-effector-only
dataset's frames, a gripper's polarity without gripper joints); the person who knows the dataset
states it in the card. :func:`set_fields` writes each ``FIELD=VALUE`` (VALUE as JSON, else as a
string; ``identity`` for the identity transform) into the card, drops the blocks derived from the
conventions (``oxe``, ``layout``: :func:`~xembody.normalize.card.parse.write_card` writes them
again), and writes the card back only if it validates.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from xembody.errors import ConfigError

#: What ``identity`` stands for: the identity transform.
IDENTITY = {"translation": [0.0, 0.0, 0.0], "quaternion_xyzw": [0.0, 0.0, 0.0, 1.0]}


def _value(text: str) -> Any:
    if text == "identity":
        return IDENTITY
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def set_fields(path: str | os.PathLike[str], assignments: Sequence[str]) -> Path:
    """Apply ``FIELD=VALUE`` assignments to the card at ``path`` (module docstring); returns the
    path written. Raises :class:`~xembody.errors.ConfigError` naming the file and the field; the
    card is then left as it was."""
    from xembody.normalize.card.parse import card_from_dict, read_document, write_card

    card_path = Path(path)
    document = read_document(card_path)
    for assignment in assignments:
        name, sep, text = assignment.partition("=")
        if not sep or not name:
            raise ConfigError(f"{assignment!r}: expected FIELD=VALUE")
        node = document
        keys = name.split(".")
        for key in keys[:-1]:
            if not isinstance(node, dict) or key not in node:
                raise ConfigError(f"{card_path}, field {name!r}: no {key!r} in the card")
            node = node[key]
        if not isinstance(node, dict):
            raise ConfigError(
                f"{card_path}, field {name!r}: {'.'.join(keys[:-1])!r} is not an object"
            )
        node[keys[-1]] = _value(text)
    document.pop("oxe", None)
    document.pop("layout", None)
    return write_card(card_from_dict(document, str(card_path)), card_path)


__all__ = ["IDENTITY", "set_fields"]
