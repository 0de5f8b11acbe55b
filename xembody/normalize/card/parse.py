"""Reading an embodiment card: every field validated, errors naming the file and the field.

:func:`load_card` / :func:`read_card` / :func:`card_from_dict` -> :class:`~.model.EmbodimentCard`
or :class:`~.model.CardError` (``<file>, field 'action.fields.rotation.order': ...``). Unknown keys
are refused with the closest valid name, so a typo in a hand edit is not silently ignored; the
``oxe`` block, derived from the fields, must agree with them. :func:`write_card` writes atomically
and only what reads back.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from xembody.errors import ConfigError, closest
from xembody.normalize.card.model import (
    ACTION_KINDS,
    ANGLE_UNITS,
    EULER_AXES,
    EULER_ORDERS,
    FRAMES,
    GRIPPER_MODES,
    GRIPPER_QUANTITIES,
    LENGTH_UNITS,
    NORMALIZATIONS,
    OXE_ACTION_ENCODINGS,
    OXE_STATE_ENCODINGS,
    POLARITIES,
    ROTATION_SIZES,
    SCHEMA,
    SCHEMA_VERSION,
    UNDETERMINED,
    ActionSpec,
    CardError,
    EmbodimentCard,
    Frames,
    GripperField,
    JointsField,
    Normalization,
    PositionField,
    RobotIdentity,
    RotationField,
    Slot,
    StateSpec,
    _undetermined,
)


@dataclass(frozen=True)
class _At:
    """Where a value sits: the file (or ``<card>``) and the dotted field path."""

    where: str
    path: str

    def __truediv__(self, key: str | int) -> _At:
        if isinstance(key, int):
            return _At(self.where, f"{self.path}[{key}]")
        return _At(self.where, f"{self.path}.{key}" if self.path else key)

    def fail(self, message: str) -> CardError:
        return CardError(f"{self.where}, field {self.path!r}: {message}")


def _object(at: _At, value: Any, required: Sequence[str], optional: Sequence[str]) -> dict:
    if not isinstance(value, Mapping):
        raise at.fail(f"expected an object, found {value!r}")
    known = (*required, *optional)
    for key in value:
        if key not in known:
            raise (at / str(key)).fail(
                f"unknown key; expected one of {list(known)}{closest(str(key), known)}"
            )
    for key in required:
        if key not in value:
            raise (at / key).fail("missing")
    return dict(value)


def _choice(at: _At, value: Any, choices: Sequence[str], *, undetermined: bool = True) -> str:
    if undetermined and _undetermined(value):
        return UNDETERMINED
    valid = [*choices, *([UNDETERMINED] if undetermined else [])]
    if not isinstance(value, str) or value not in valid:
        raise at.fail(f"expected one of {valid}, found {value!r}{closest(str(value), valid)}")
    return value


def _text(at: _At, value: Any) -> str:
    if not isinstance(value, str):
        raise at.fail(f"expected a string, found {value!r}")
    return value


def _number(at: _At, value: Any, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise at.fail(f"expected a number, found {value!r}")
    number = float(value)
    if not math.isfinite(number) or (positive and number <= 0):
        raise at.fail(f"expected a {'positive ' if positive else ''}finite number, found {value!r}")
    return number


def _numbers(at: _At, value: Any, size: int | None = None) -> tuple[float, ...]:
    if not isinstance(value, list | tuple):
        raise at.fail(f"expected a list of numbers, found {value!r}")
    if size is not None and len(value) != size:
        raise at.fail(f"expected {size} numbers, found {len(value)}")
    return tuple(_number(at / i, v) for i, v in enumerate(value))


def _integer(at: _At, value: Any, *, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise at.fail(f"expected an integer >= {minimum}, found {value!r}")
    return int(value)


def _index(at: _At, value: Any) -> tuple[int, int]:
    if (
        not isinstance(value, list | tuple)
        or len(value) != 2
        or any(isinstance(v, bool) or not isinstance(v, int) for v in value)
        or not 0 <= value[0] < value[1]
    ):
        raise at.fail(f"expected [start, stop) with 0 <= start < stop, found {value!r}")
    return int(value[0]), int(value[1])


def _range(at: _At, value: Any) -> tuple[float, float] | str:
    if _undetermined(value):
        return UNDETERMINED
    pair = _numbers(at, value, 2)
    if pair[0] >= pair[1]:
        raise at.fail(f"expected [low, high] with low < high, found {list(value)}")
    return pair[0], pair[1]


def _normalization(at: _At, value: Any, size: int) -> Normalization | str | None:
    if value is None:
        return None
    if _undetermined(value):
        return UNDETERMINED
    raw = _object(at, value, ["type"], ["mean", "std", "low", "high"])
    kind = _choice(at / "type", raw["type"], NORMALIZATIONS, undetermined=False)
    if kind == "mean_std":
        for key in ("mean", "std"):
            if key not in raw:
                raise (at / key).fail("missing (a mean_std normalization needs mean and std)")
        std = _numbers(at / "std", raw["std"], size)
        if any(s <= 0 for s in std):
            raise (at / "std").fail(f"expected positive numbers, found {list(std)}")
        return Normalization(kind, mean=_numbers(at / "mean", raw["mean"], size), std=std)
    for key in ("low", "high"):
        if key not in raw:
            raise (at / key).fail("missing (a bounds normalization needs low and high)")
    low, high = _numbers(at / "low", raw["low"], size), _numbers(at / "high", raw["high"], size)
    if any(lo >= hi for lo, hi in zip(low, high, strict=True)):
        raise (at / "high").fail(f"expected high > low per column, found {list(high)}")
    return Normalization(kind, low=low, high=high)


def _slot(at: _At, raw: Mapping[str, Any], default_key: str | None) -> Slot:
    key = raw.get("key", default_key)
    if key is None:
        raise (at / "key").fail("missing (no key here and none on the enclosing block)")
    return Slot(_text(at / "key", key), _index(at / "index", raw.get("index")))


def _scaling(at: _At, raw: Mapping[str, Any], size: int) -> dict[str, Any]:
    scale = raw.get("scale")
    if scale is not None and not _undetermined(scale):
        scale = _number(at / "scale", scale, positive=True)
    normalization = _normalization(at / "normalization", raw.get("normalization"), size)
    if scale is not None and normalization is not None:
        raise (at / "normalization").fail(
            "give scale or normalization, not both (scale: stored = value / scale)"
        )
    clip = raw.get("clip")
    if clip is not None:
        pair = _numbers(at / "clip", clip, 2)
        if pair[0] >= pair[1]:
            raise (at / "clip").fail(f"expected [low, high] with low < high, found {list(clip)}")
        clip = pair
    return {"scale": scale, "normalization": normalization, "clip": clip}


_SCALING_KEYS = ("scale", "normalization", "clip")


def _position(at: _At, value: Any, default_key: str | None, *, action: bool) -> PositionField:
    raw = _object(
        at, value, ["index"], ["key", "mode", "units", "frame", *_SCALING_KEYS, "description"]
    )
    slot = _slot(at, raw, default_key)
    if slot.size != 3:
        raise (at / "index").fail(
            f"a position has 3 columns, found {slot.size} in {list(slot.index)}"
        )
    mode = _choice(at / "mode", raw.get("mode", "delta" if action else "absolute"),
                   ("absolute", "delta"))  # fmt: skip
    if not action and mode == "delta":
        raise (at / "mode").fail("a state position is absolute, found 'delta'")
    return PositionField(
        slot,
        units=_choice(at / "units", raw.get("units", "m"), tuple(LENGTH_UNITS)),
        mode=mode,
        frame=_choice(at / "frame", raw.get("frame", "base"), FRAMES),
        description=str(raw.get("description", "")),
        **_scaling(at, raw, 3),
    )


def _rotation(at: _At, value: Any, default_key: str | None, *, action: bool) -> RotationField:
    raw = _object(
        at,
        value,
        ["index", "representation"],
        ["key", "mode", "order", "axes", "units", "frame", *_SCALING_KEYS, "description"],
    )
    slot = _slot(at, raw, default_key)
    rep = _choice(at / "representation", raw["representation"], tuple(ROTATION_SIZES))
    if rep != UNDETERMINED and slot.size != ROTATION_SIZES[rep]:
        raise (at / "index").fail(
            f"representation {rep!r} has {ROTATION_SIZES[rep]} columns, the index "
            f"{list(slot.index)} has {slot.size}"
        )
    order = axes = units = None
    if rep in ("euler", UNDETERMINED):
        if rep == "euler" or "order" in raw:
            if "order" not in raw:
                raise (at / "order").fail(
                    f"missing (Euler angles need one of {list(EULER_ORDERS)})"
                )
            order = _choice(at / "order", raw["order"], EULER_ORDERS)
        if rep == "euler" or "axes" in raw:
            if "axes" not in raw:
                raise (at / "axes").fail("missing (Euler angles are extrinsic or intrinsic)")
            axes = _choice(at / "axes", raw["axes"], EULER_AXES)
    else:
        for key in ("order", "axes"):
            if key in raw:
                raise (at / key).fail(f"only Euler angles have an {key}; representation is {rep!r}")
    if rep in ("euler", "rotvec", UNDETERMINED):
        if rep != UNDETERMINED or "units" in raw:
            if "units" not in raw:
                raise (at / "units").fail(f"missing (angles of a {rep} are in rad or deg)")
            units = _choice(at / "units", raw["units"], tuple(ANGLE_UNITS))
    elif "units" in raw:
        raise (at / "units").fail(f"a {rep} has no angle units; remove 'units'")
    mode = _choice(at / "mode", raw.get("mode", "delta" if action else "absolute"),
                   ("absolute", "delta"))  # fmt: skip
    if not action and mode == "delta":
        raise (at / "mode").fail("a state orientation is absolute, found 'delta'")
    return RotationField(
        slot,
        representation=rep,
        order=order,
        axes=axes,
        units=units,
        mode=mode,
        frame=_choice(at / "frame", raw.get("frame", "base"), FRAMES),
        description=str(raw.get("description", "")),
        **_scaling(at, raw, slot.size),
    )


def _gripper(at: _At, value: Any, default_key: str | None) -> GripperField:
    raw = _object(
        at, value, ["index"],
        ["key", "quantity", "range", "polarity", "mode", "units", "description"],
    )  # fmt: skip
    slot = _slot(at, raw, default_key)
    if slot.size != 1:
        raise (at / "index").fail(
            f"a gripper has 1 column, found {slot.size} in {list(slot.index)}"
        )
    quantity = _choice(at / "quantity", raw.get("quantity", "opening"), GRIPPER_QUANTITIES)
    units = raw.get("units")
    if quantity == "width":
        units = _choice(at / "units", units if units is not None else "m", tuple(LENGTH_UNITS))
    elif quantity == "joint":
        units = _choice(at / "units", units if units is not None else "rad",
                        (*ANGLE_UNITS, *LENGTH_UNITS))  # fmt: skip
    elif units is not None:
        raise (at / "units").fail(f"a gripper {quantity!r} has no units; remove 'units'")
    return GripperField(
        slot,
        quantity=quantity,
        range=_range(at / "range", raw.get("range", [0.0, 1.0])),
        polarity=_choice(at / "polarity", raw.get("polarity", "high_is_open"), POLARITIES),
        mode=_choice(at / "mode", raw.get("mode", "absolute"), GRIPPER_MODES),
        units=units,
        description=str(raw.get("description", "")),
    )


def _joints(at: _At, value: Any, default_key: str | None) -> JointsField:
    raw = _object(
        at, value, ["index"],
        ["key", "names", "units", "mask_key", *_SCALING_KEYS, "description"],
    )  # fmt: skip
    slot = _slot(at, raw, default_key)
    names_raw = raw.get("names", [])
    names: tuple[str, ...] | str
    if _undetermined(names_raw):
        names = UNDETERMINED
    else:
        if not isinstance(names_raw, list) or not all(isinstance(n, str) for n in names_raw):
            raise (at / "names").fail(f"expected a list of joint names, found {names_raw!r}")
        if names_raw and len(names_raw) != slot.size:
            raise (at / "names").fail(
                f"{len(names_raw)} names for the {slot.size} columns of index {list(slot.index)}"
            )
        names = tuple(names_raw)
    mask_key = raw.get("mask_key")
    scaling = _scaling(at, raw, slot.size)
    if scaling.pop("clip") is not None:
        raise (at / "clip").fail("joints are not clipped; remove 'clip'")
    return JointsField(
        slot,
        names=names,
        units=_choice(at / "units", raw.get("units", "rad"), tuple(ANGLE_UNITS)),
        mask_key=None if mask_key is None else _text(at / "mask_key", mask_key),
        description=str(raw.get("description", "")),
        **scaling,
    )


_TOP_REQUIRED = ("schema", "schema_version", "name", "action")


_TOP_OPTIONAL = (
    "description", "oxe", "control_hz", "robots", "frames", "state", "joints", "timestamps",
    "cameras", "reasons",
)  # fmt: skip


def _transform(at: _At, value: Any) -> Any:
    from xembody.robots.transforms import Transform

    if _undetermined(value):
        return None
    try:
        return Transform.from_dict(value)
    except ConfigError as exc:
        raise at.fail(str(exc)) from None


def _robot(at: _At, value: Any) -> RobotIdentity:
    raw = _object(
        at, value, ["name"],
        ["urdf", "urdf_sha256", "base_link", "ee_link", "joint_names", "T_canonical_urdfbase",
         "T_ee_tcp", "gripper_width_range"],
    )  # fmt: skip
    text = {
        k: _text(at / k, raw[k])
        for k in ("urdf", "urdf_sha256", "base_link", "ee_link")
        if k in raw
    }
    sha = text.get("urdf_sha256")
    if sha is not None and (len(sha) != 64 or any(c not in "0123456789abcdef" for c in sha)):
        raise (at / "urdf_sha256").fail(f"expected 64 lowercase hex digits, found {sha!r}")
    names = raw.get("joint_names", [])
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise (at / "joint_names").fail(f"expected a list of joint names, found {names!r}")
    width = raw.get("gripper_width_range")
    return RobotIdentity(
        name=_text(at / "name", raw["name"]),
        urdf=text.get("urdf"),
        urdf_sha256=sha,
        base_link=text.get("base_link"),
        ee_link=text.get("ee_link"),
        joint_names=tuple(names),
        T_canonical_urdfbase=(
            _transform(at / "T_canonical_urdfbase", raw["T_canonical_urdfbase"])
            if "T_canonical_urdfbase" in raw else None
        ),
        T_ee_tcp=_transform(at / "T_ee_tcp", raw["T_ee_tcp"]) if "T_ee_tcp" in raw else None,
        gripper_width_range=None if width is None else _numbers(at / "gripper_width_range", width, 2),  # type: ignore[arg-type]
    )  # fmt: skip


def _block_header(at: _At, raw: Mapping[str, Any]) -> tuple[str | None, int | None]:
    key = None if raw.get("key") is None else _text(at / "key", raw["key"])
    size = None if raw.get("size") is None else _integer(at / "size", raw["size"], minimum=1)
    return key, size


def _check_within(at: _At, size: int | None, key: str | None, pieces: Mapping[str, Any]) -> None:
    """Every field of the block on the block's key lies inside ``size``; no two overlap."""
    taken: list[tuple[str, tuple[int, int]]] = []
    for name, piece in pieces.items():
        if piece is None:
            continue
        slot: Slot = piece.slot
        if slot.key != key:
            continue
        if size is not None and slot.index[1] > size:
            raise (at / "fields" / name / "index").fail(
                f"{list(slot.index)} runs past the block's size {size}"
            )
        for other, index in taken:
            if slot.index[0] < index[1] and index[0] < slot.index[1]:
                raise (at / "fields" / name / "index").fail(
                    f"{list(slot.index)} overlaps field {other!r} {list(index)}"
                )
        taken.append((name, slot.index))


def _state(at: _At, value: Any) -> StateSpec | None:
    if value is None:
        return None
    raw = _object(at, value, ["fields"], ["key", "size", "description"])
    key, size = _block_header(at, raw)
    fields_at = at / "fields"
    fields = _object(fields_at, raw["fields"], [], ["position", "rotation", "gripper"])
    pieces: dict[str, Any] = {
        "position": None if fields.get("position") is None
        else _position(fields_at / "position", fields["position"], key, action=False),
        "rotation": None if fields.get("rotation") is None
        else _rotation(fields_at / "rotation", fields["rotation"], key, action=False),
        "gripper": None if fields.get("gripper") is None
        else _gripper(fields_at / "gripper", fields["gripper"], key),
    }  # fmt: skip
    if pieces["rotation"] is not None and pieces["position"] is None:
        raise (fields_at / "position").fail("missing (a state with a rotation needs a position)")
    _check_within(at, size, key, pieces)
    return StateSpec(key, size, description=str(raw.get("description", "")), **pieces)


def _action(at: _At, value: Any) -> ActionSpec:
    raw = _object(at, value, ["kind", "fields"], ["key", "size", "lag", "description"])
    key, size = _block_header(at, raw)
    kind = _choice(at / "kind", raw["kind"], ACTION_KINDS)
    lag_raw = raw.get("lag", 1)
    lag: int | str = UNDETERMINED if _undetermined(lag_raw) else _integer(at / "lag", lag_raw)
    fields_at = at / "fields"
    fields = _object(fields_at, raw["fields"], [], ["translation", "rotation", "joints", "gripper"])
    ee = kind.startswith("ee_")
    joint = kind.startswith("joint_")
    pieces: dict[str, Any] = {
        "translation": None if fields.get("translation") is None
        else _position(fields_at / "translation", fields["translation"], key, action=True),
        "rotation": None if fields.get("rotation") is None
        else _rotation(fields_at / "rotation", fields["rotation"], key, action=True),
        "joints": None if fields.get("joints") is None
        else _joints(fields_at / "joints", fields["joints"], key),
        "gripper": None if fields.get("gripper") is None
        else _gripper(fields_at / "gripper", fields["gripper"], key),
    }  # fmt: skip
    if ee and pieces["joints"] is not None:
        raise (fields_at / "joints").fail(f"an {kind} action has no joints field")
    if joint and (pieces["translation"] is not None or pieces["rotation"] is not None):
        raise (fields_at / "translation").fail(f"a {kind} action has no translation/rotation")
    if ee and pieces["translation"] is None:
        raise (fields_at / "translation").fail(f"missing (an {kind} action has a translation)")
    if joint and pieces["joints"] is None:
        raise (fields_at / "joints").fail(f"missing (a {kind} action has joints)")
    want = "absolute" if kind == "ee_absolute" else "delta"
    for name in ("translation", "rotation"):
        piece = pieces[name]
        if ee and piece is not None and piece.mode != want:
            raise (fields_at / name / "mode").fail(
                f"an {kind} action's {name} is {want}, found {piece.mode!r}"
            )
    _check_within(at, size, key, pieces)
    return ActionSpec(key, size, kind, lag, description=str(raw.get("description", "")), **pieces)


def _frames(at: _At, value: Any) -> Frames:
    if value is None:
        return Frames(T_canonical_base=None, T_ee_tcp=None)
    raw = _object(at, value, [], ["base", "tcp", "T_canonical_base", "T_ee_tcp"])
    return Frames(
        base=str(raw.get("base", "")),
        tcp=str(raw.get("tcp", "")),
        T_canonical_base=_transform(at / "T_canonical_base", raw.get("T_canonical_base", UNDETERMINED)),
        T_ee_tcp=_transform(at / "T_ee_tcp", raw.get("T_ee_tcp", UNDETERMINED)),
    )  # fmt: skip


def card_from_dict(document: Any, where: str = "<card>") -> EmbodimentCard:
    """The :class:`EmbodimentCard` of a parsed JSON document; :class:`CardError` naming ``where``
    and the field otherwise."""
    top = _At(where, "")
    raw = _object(_At(where, "<top level>"), document, _TOP_REQUIRED, _TOP_OPTIONAL)
    if raw["schema"] != SCHEMA:
        raise (top / "schema").fail(f"expected {SCHEMA!r}, found {raw['schema']!r}")
    version = raw["schema_version"]
    if version != SCHEMA_VERSION:
        raise (top / "schema_version").fail(
            f"this xembody reads version {SCHEMA_VERSION}, found {version!r}"
        )
    name = _text(top / "name", raw["name"])
    control = raw.get("control_hz", UNDETERMINED)
    control_hz: float | str = (
        UNDETERMINED
        if _undetermined(control)
        else _number(top / "control_hz", control, positive=True)
    )
    robots_raw = raw.get("robots", [])
    if not isinstance(robots_raw, list):
        raise (top / "robots").fail(f"expected a list of robots, found {robots_raw!r}")
    robots = tuple(_robot(top / "robots" / i, r) for i, r in enumerate(robots_raw))
    joints_raw = raw.get("joints")
    cameras = raw.get("cameras", {})
    if not isinstance(cameras, Mapping) or not all(isinstance(v, str) for v in cameras.values()):
        raise (top / "cameras").fail(
            f"expected an object of camera key -> meaning, found {cameras!r}"
        )
    reasons = raw.get("reasons", {})
    if not isinstance(reasons, Mapping) or not all(isinstance(v, str) for v in reasons.values()):
        raise (top / "reasons").fail(f"expected an object of field -> reason, found {reasons!r}")
    timestamps = raw.get("timestamps")
    card = EmbodimentCard(
        name=name,
        description=str(raw.get("description", "")),
        action=_action(top / "action", raw["action"]),
        state=_state(top / "state", raw.get("state")),
        joints=None if joints_raw is None else _joints(top / "joints", joints_raw, None),
        timestamps=None if timestamps is None else _text(top / "timestamps", timestamps),
        control_hz=control_hz,
        robots=robots,
        frames=_frames(top / "frames", raw.get("frames")),
        cameras=dict(cameras),
        reasons=dict(reasons),
    )  # fmt: skip
    oxe = raw.get("oxe")
    if oxe is not None:
        _check_oxe(top / "oxe", oxe, card)
    return card


def _check_oxe(at: _At, value: Any, card: EmbodimentCard) -> None:
    """The ``oxe`` block, derived from the fields, must agree with them (a hand edit of one)."""
    raw = _object(
        at, value, [],
        ["action_encoding", "action_encoding_value", "state_encoding", "state_encoding_value"],
    )  # fmt: skip
    for name, derived, table in (
        ("action_encoding", card.oxe_action_encoding, OXE_ACTION_ENCODINGS),
        ("state_encoding", card.oxe_state_encoding, OXE_STATE_ENCODINGS),
    ):
        if name in raw and raw[name] != derived:
            raise (at / name).fail(
                f"{raw[name]!r} does not match the card's fields, which give {derived!r}"
            )
        key = f"{name}_value"
        if key in raw and raw[key] != table.get(derived):
            raise (at / key).fail(
                f"expected {table.get(derived)!r} ({derived}), found {raw[key]!r}"
            )


def read_card(text: str, where: str = "<card>") -> EmbodimentCard:
    """The card in JSON ``text``; ``where`` names it in errors."""
    try:
        document = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CardError(
            f"{where}: not JSON ({exc.msg} at line {exc.lineno} column {exc.colno})"
        ) from None
    return card_from_dict(document, where)


def load_card(path: str | os.PathLike[str]) -> EmbodimentCard:
    """The card in the file ``path`` (validated; :class:`CardError` naming the file and field)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CardError(f"{path}: card not found") from None
    except IsADirectoryError:
        raise CardError(f"{path}: is a directory, expected an embodiment card (.json)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CardError(f"{path}: cannot read the card ({exc})") from None
    return read_card(text, str(path))


def write_card(card: EmbodimentCard, path: str | os.PathLike[str]) -> Path:
    """Write ``card`` to ``path`` atomically (a reader sees the old file or the new one)."""
    from xembody._atomic import atomic_write_text

    text = card.to_json()
    card_from_dict(json.loads(text), str(path))  # what is written reads back
    atomic_write_text(Path(path), text)
    return Path(path)


__all__ = [
    "card_from_dict",
    "load_card",
    "read_card",
    "write_card",
]
