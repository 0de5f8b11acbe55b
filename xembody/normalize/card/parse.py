"""Reading an embodiment card: every field validated, errors naming the file and the field.

:func:`load_card` / :func:`read_card` / :func:`card_from_dict` -> :class:`~.model.EmbodimentCard`
or :class:`~.model.CardError` (``<file>, field 'conventions.action.rotation': ...``). Unknown keys
are refused with the closest valid name, so a typo in a hand edit is not silently ignored. The
``conventions`` block is read by :meth:`Conventions.from_dict` (the vocabulary's own checks); the
derived ``oxe`` and ``layout`` blocks, where present, must agree with it (edit the conventions,
and delete or rewrite the derived blocks). :func:`write_card` writes atomically and only what
reads back.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from xembody.errors import ConfigError, closest
from xembody.normalize.card.model import (
    OXE_ACTION_ENCODINGS,
    OXE_STATE_ENCODINGS,
    SCHEMA,
    SCHEMA_VERSION,
    CardError,
    CardKeys,
    EmbodimentCard,
    RobotIdentity,
    layout,
)
from xembody.normalize.conventions import Conventions

_TOP_REQUIRED = ("schema", "schema_version", "name", "conventions")
_TOP_OPTIONAL = ("description", "oxe", "robots", "keys", "layout", "cameras")
_ROBOT_KEYS = (
    "urdf", "urdf_sha256", "base_link", "ee_link", "joint_names", "T_canonical_urdfbase",
    "T_ee_tcp", "gripper_width_range",
)  # fmt: skip


def _fail(where: str, path: str, message: str) -> CardError:
    return CardError(f"{where}, field {path!r}: {message}")


def _object(
    where: str, path: str, value: Any, required: Sequence[str], optional: Sequence[str]
) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise _fail(where, path or "<top level>", f"expected an object, found {value!r}")
    known = (*required, *optional)
    for key in value:
        if key not in known:
            raise _fail(
                where,
                f"{path}.{key}" if path else str(key),
                f"unknown key; expected one of {list(known)}{closest(str(key), known)}",
            )
    for key in required:
        if key not in value:
            raise _fail(where, f"{path}.{key}" if path else key, "missing")
    return dict(value)


def _text(where: str, path: str, value: Any, *, optional: bool = False) -> Any:
    if value is None and optional:
        return None
    if not isinstance(value, str) or not value:
        raise _fail(where, path, f"expected a non-empty string, found {value!r}")
    return value


def _names(where: str, path: str, value: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise _fail(where, path, f"expected a list of names, found {value!r}")
    return tuple(value)


def _conventions(where: str, value: Any) -> Conventions:
    try:
        return Conventions.from_dict(value)
    except ConfigError as exc:
        path, message = _dotted(str(exc))
        raise _fail(where, "conventions" + (f".{path}" if path else ""), message) from None


def _dotted(text: str) -> tuple[str, str]:
    """``("action.gripper.polarity", "expected ...")`` from the vocabulary's message
    ``"action.gripper: gripper.polarity: expected ..."`` (leading field names, nested)."""
    parts: list[str] = []
    rest = text
    while True:
        head, sep, tail = rest.partition(": ")
        if not sep or not head or any(c in head for c in " '\"[("):
            break
        names = [n for n in head.split(".") if n != "conventions"]
        if parts and names and parts[-1] == names[0]:
            names = names[1:]
        parts += names
        rest = tail
    return ".".join(parts), rest


def _keys(where: str, value: Any) -> CardKeys:
    if value is None:
        return CardKeys()
    known = ("state", "action", "joints", "joints_mask", "gripper_joints", "timestamps",
             "object_state")  # fmt: skip
    raw = _object(where, "keys", value, [], known)
    state = _names(where, "keys.state", raw.get("state", []))
    action = _names(where, "keys.action", raw.get("action", ["action"]))
    if not action:
        raise _fail(where, "keys.action", "expected at least one key, found none")
    return CardKeys(
        state=state,
        action=action,
        joints=_text(where, "keys.joints", raw.get("joints"), optional=True),
        joints_mask=_text(where, "keys.joints_mask", raw.get("joints_mask"), optional=True),
        gripper_joints=_text(
            where, "keys.gripper_joints", raw.get("gripper_joints"), optional=True
        ),
        timestamps=_text(where, "keys.timestamps", raw.get("timestamps"), optional=True),
        object_state=_text(where, "keys.object_state", raw.get("object_state"), optional=True),
    )


def _transform(where: str, path: str, value: Any) -> Any:
    from xembody.robots.transforms import Transform

    try:
        return Transform.from_dict(value)
    except ConfigError as exc:
        raise _fail(where, path, str(exc)) from None


def _robot(where: str, path: str, value: Any) -> RobotIdentity:
    raw = _object(where, path, value, ["name"], _ROBOT_KEYS)
    text = {
        k: _text(where, f"{path}.{k}", raw[k])
        for k in ("urdf", "urdf_sha256", "base_link", "ee_link")
        if k in raw
    }
    sha = text.get("urdf_sha256")
    if sha is not None and (len(sha) != 64 or any(c not in "0123456789abcdef" for c in sha)):
        raise _fail(
            where, f"{path}.urdf_sha256", f"expected 64 lowercase hex digits, found {sha!r}"
        )
    width = raw.get("gripper_width_range")
    if width is not None:
        if (
            not isinstance(width, list)
            or len(width) != 2
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in width)
            or not all(math.isfinite(v) for v in width)
            or width[0] > width[1]
        ):
            raise _fail(
                where,
                f"{path}.gripper_width_range",
                f"expected [low, high] metres, found {width!r}",
            )
        width = (float(width[0]), float(width[1]))
    return RobotIdentity(
        name=_text(where, f"{path}.name", raw["name"]),
        urdf=text.get("urdf"),
        urdf_sha256=sha,
        base_link=text.get("base_link"),
        ee_link=text.get("ee_link"),
        joint_names=_names(where, f"{path}.joint_names", raw.get("joint_names", [])),
        T_canonical_urdfbase=(
            _transform(where, f"{path}.T_canonical_urdfbase", raw["T_canonical_urdfbase"])
            if "T_canonical_urdfbase" in raw
            else None
        ),
        T_ee_tcp=(
            _transform(where, f"{path}.T_ee_tcp", raw["T_ee_tcp"]) if "T_ee_tcp" in raw else None
        ),
        gripper_width_range=width,
    )


def _check_oxe(where: str, value: Any, card: EmbodimentCard) -> None:
    raw = _object(
        where, "oxe", value, [],
        ["action_encoding", "action_encoding_value", "state_encoding", "state_encoding_value"],
    )  # fmt: skip
    for name, derived, table in (
        ("action_encoding", card.oxe_action_encoding, OXE_ACTION_ENCODINGS),
        ("state_encoding", card.oxe_state_encoding, OXE_STATE_ENCODINGS),
    ):
        if name in raw and raw[name] != derived:
            raise _fail(
                where,
                f"oxe.{name}",
                f"{raw[name]!r} does not match the conventions, which give {derived!r} (this "
                "block is derived: edit the conventions)",
            )
        key = f"{name}_value"
        if key in raw and raw[key] != table.get(derived):
            raise _fail(
                where,
                f"oxe.{key}",
                f"expected {table.get(derived)!r} ({derived}), found {raw[key]!r}",
            )


def _check_layout(where: str, value: Any, card: EmbodimentCard) -> None:
    """A stated ``layout`` equals the one the conventions give, entry by entry."""
    derived = json.loads(json.dumps(layout(card.conventions, card.keys)))
    if not isinstance(value, Mapping):
        raise _fail(where, "layout", f"expected an object, found {value!r}")
    for vector in sorted(set(value) | set(derived)):
        mine, theirs = value.get(vector), derived.get(vector)
        path = f"layout.{vector}"
        if not isinstance(mine, list) or theirs is None or len(mine) != len(theirs):
            raise _fail(
                where,
                path,
                f"does not match the conventions, which give {theirs!r} (this block is derived: "
                "edit the conventions, delete 'layout' and write the card again)",
            )
        for i, (a, b) in enumerate(zip(mine, theirs, strict=True)):
            if a == b:
                continue
            keys = sorted(set(a) | set(b)) if isinstance(a, Mapping) else []
            bad = [k for k in keys if a.get(k) != b.get(k)]
            detail = (
                f"{bad[0]} is {a.get(bad[0])!r}, the conventions give {b.get(bad[0])!r}"
                if bad
                else f"{a!r} differs from {b!r}"
            )
            raise _fail(
                where,
                f"{path}[{i}]" + (f".{bad[0]}" if bad else ""),
                f"{detail} (this block is derived: edit the conventions, delete 'layout' and "
                "write the card again)",
            )


def card_from_dict(document: Any, where: str = "<card>") -> EmbodimentCard:
    """The :class:`EmbodimentCard` of a parsed JSON document; :class:`CardError` naming ``where``
    and the field otherwise."""
    raw = _object(where, "", document, _TOP_REQUIRED, _TOP_OPTIONAL)
    if raw["schema"] != SCHEMA:
        raise _fail(where, "schema", f"expected {SCHEMA!r}, found {raw['schema']!r}")
    if raw["schema_version"] != SCHEMA_VERSION:
        raise _fail(
            where,
            "schema_version",
            f"this xembody reads version {SCHEMA_VERSION}, found {raw['schema_version']!r}",
        )
    robots_raw = raw.get("robots", [])
    if not isinstance(robots_raw, list):
        raise _fail(where, "robots", f"expected a list of robots, found {robots_raw!r}")
    cameras = raw.get("cameras", {})
    if not isinstance(cameras, Mapping) or not all(isinstance(v, str) for v in cameras.values()):
        raise _fail(where, "cameras", f"expected an object of key -> meaning, found {cameras!r}")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise _fail(where, "description", f"expected a string, found {description!r}")
    card = EmbodimentCard(
        name=_text(where, "name", raw["name"]),
        conventions=_conventions(where, raw["conventions"]),
        keys=_keys(where, raw.get("keys")),
        robots=tuple(_robot(where, f"robots[{i}]", r) for i, r in enumerate(robots_raw)),
        cameras=dict(cameras),
        description=description,
    )
    if raw.get("oxe") is not None:
        _check_oxe(where, raw["oxe"], card)
    if raw.get("layout") is not None:
        _check_layout(where, raw["layout"], card)
    return card


def read_card(text: str, where: str = "<card>") -> EmbodimentCard:
    """The card in JSON ``text``; ``where`` names it in errors."""
    return card_from_dict(_json(text, where), where)


def _json(text: str, where: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise CardError(
            f"{where}: not JSON ({exc.msg} at line {exc.lineno} column {exc.colno})"
        ) from None


def read_document(path: str | os.PathLike[str]) -> Any:
    """The JSON document in the card file ``path``, not yet validated (:class:`CardError` naming
    the file when it cannot be read or is not JSON)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CardError(f"{path}: card not found") from None
    except IsADirectoryError:
        raise CardError(f"{path}: is a directory, expected an embodiment card (.json)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CardError(f"{path}: cannot read the card ({exc})") from None
    return _json(text, str(path))


def load_card(path: str | os.PathLike[str]) -> EmbodimentCard:
    """The card in the file ``path`` (validated; :class:`CardError` naming the file and field)."""
    return card_from_dict(read_document(path), str(path))


def write_card(card: EmbodimentCard, path: str | os.PathLike[str]) -> Path:
    """Write ``card`` to ``path`` atomically (a reader sees the old file or the new one); a card
    that would not read back is refused before anything is written."""
    from xembody._atomic import atomic_write_text

    try:
        text = card.to_json()
    except (ConfigError, ValueError, TypeError) as exc:
        raise CardError(f"{path}: cannot write the card ({exc})") from None
    read_card(text, str(path))
    atomic_write_text(Path(path), text)
    return Path(path)


__all__ = ["card_from_dict", "load_card", "read_card", "read_document", "write_card"]
