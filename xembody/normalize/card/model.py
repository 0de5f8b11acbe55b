"""The embodiment card's data model: conventions, where the fields are, which robot, OXE names.

A card is :class:`~xembody.normalize.conventions.Conventions` (the one convention vocabulary,
every field possibly undetermined) plus what a file needs beside it: the feature ``keys`` the
state, action, joints and timestamps are read from, the robots (URDF identity), the cameras, and
two blocks derived from the conventions for readers: OXE's ``action_encoding`` /
``state_encoding`` and the field-by-field ``layout``. :mod:`.parse` reads and validates a card,
:mod:`.xdemo` builds xdemo's own.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from xembody.errors import ConfigError
from xembody.normalize import conventions as cv
from xembody.normalize.rotations import ROTATION_SIZES, has_angles
from xembody.robots.transforms import Transform

#: ``schema`` of every card; ``schema_version`` is :data:`SCHEMA_VERSION`.
SCHEMA = "xembody/embodiment-card"
SCHEMA_VERSION = 1
#: The card's file name in a build's version directory and in exports.
CARD_FILE = "embodiment.json"

#: OXE's encodings (Octo ``octo/data/oxe/oxe_dataset_configs.py`` ``ProprioEncoding`` /
#: ``ActionEncoding``; OpenVLA ``prismatic/vla/datasets/rlds/oxe/configs.py`` ``StateEncoding``,
#: the same values): name -> the IntEnum value.
OXE_STATE_ENCODINGS: dict[str, int] = {
    "NONE": -1,
    "POS_EULER": 1,
    "POS_QUAT": 2,
    "JOINT": 3,
    "JOINT_BIMANUAL": 4,
}
OXE_ACTION_ENCODINGS: dict[str, int] = {
    "EEF_POS": 1,
    "JOINT_POS": 2,
    "JOINT_POS_BIMANUAL": 3,
    "EEF_R6": 4,
}
#: An encoding OXE has no name for (an absolute pose, joint velocities, a rotation vector state)
#: or that depends on an undetermined convention.
NO_OXE_ENCODING = "none_in_oxe"


class CardError(ConfigError):
    """An embodiment card is unreadable or invalid (names the file and the field)."""


@dataclass(frozen=True)
class CardKeys:
    """Where a card's vectors are in a dataset: each vector is its ``keys`` concatenated in order
    (``observation/state``; or fractal's ``base_pose_tool_reached`` + ``gripper_closed``).

    ``state`` ``()``: no end-effector state. ``joints``/``joints_mask``/``gripper_joints``/
    ``timestamps``/``object_state`` None: the dataset has none (``joints_mask``: a pooled build's
    mask of the real, unpadded columns; ``gripper_joints``: the native gripper joint positions;
    ``object_state``: task objects, copied as they are, xdemo's 7 numbers per object in the
    canonical base frame).
    """

    state: tuple[str, ...] = ()
    action: tuple[str, ...] = ("action",)
    joints: str | None = None
    joints_mask: str | None = None
    gripper_joints: str | None = None
    timestamps: str | None = None
    object_state: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "state": list(self.state),
            "action": list(self.action),
            "joints": self.joints,
            "joints_mask": self.joints_mask,
            "gripper_joints": self.gripper_joints,
            "timestamps": self.timestamps,
            "object_state": self.object_state,
        }


@dataclass(frozen=True)
class RobotIdentity:
    """A robot the data was recorded on: its registry ``name`` and, where known, the URDF
    (``urdf``: the registry's reference, ``urdf_sha256``: SHA-256 of the file's bytes), the links,
    the joints in column order and the two fixed transforms of docs/conventions.md ("Frames")."""

    name: str
    urdf: str | None = None
    urdf_sha256: str | None = None
    base_link: str | None = None
    ee_link: str | None = None
    joint_names: tuple[str, ...] = ()
    T_canonical_urdfbase: Transform | None = None
    T_ee_tcp: Transform | None = None
    gripper_width_range: tuple[float, float] | None = None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name}
        for key in ("urdf", "urdf_sha256", "base_link", "ee_link"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        if self.joint_names:
            out["joint_names"] = list(self.joint_names)
        for key in ("T_canonical_urdfbase", "T_ee_tcp"):
            value = getattr(self, key)
            if value is not None:
                out[key] = value.to_dict()
        if self.gripper_width_range is not None:
            out["gripper_width_range"] = list(self.gripper_width_range)
        return out


@dataclass(frozen=True)
class EmbodimentCard:
    """One card (module docstring); :meth:`to_dict` is the JSON document."""

    name: str
    conventions: cv.Conventions
    keys: CardKeys = field(default_factory=CardKeys)
    robots: tuple[RobotIdentity, ...] = ()
    cameras: Mapping[str, str] = field(default_factory=dict)
    description: str = ""

    @property
    def oxe_action_encoding(self) -> str:
        """OXE's ``action_encoding`` name, or :data:`NO_OXE_ENCODING`."""
        return oxe_action_encoding(self.conventions.action)

    @property
    def oxe_state_encoding(self) -> str:
        """OXE's ``state_encoding`` (Octo: ``proprio_encoding``) name, or :data:`NO_OXE_ENCODING`."""
        return oxe_state_encoding(self.conventions.state, self.keys)

    def undetermined(self) -> dict[str, str]:
        """``{dotted field: reason}`` of every undetermined convention (``conventions.`` prefix)."""
        return {f"conventions.{k}": v for k, v in self.conventions.undetermined().items()}

    def to_dict(self) -> dict[str, Any]:
        action_encoding, state_encoding = self.oxe_action_encoding, self.oxe_state_encoding
        out: dict[str, Any] = {
            "schema": SCHEMA,
            "schema_version": SCHEMA_VERSION,
            "name": self.name,
        }
        if self.description:
            out["description"] = self.description
        out["oxe"] = {
            "action_encoding": action_encoding,
            "action_encoding_value": OXE_ACTION_ENCODINGS.get(action_encoding),
            "state_encoding": state_encoding,
            "state_encoding_value": OXE_STATE_ENCODINGS.get(state_encoding),
        }
        out["robots"] = [r.to_dict() for r in self.robots]
        out["keys"] = self.keys.to_dict()
        out["conventions"] = self.conventions.to_dict()
        out["layout"] = layout(self.conventions, self.keys)
        if self.cameras:
            out["cameras"] = dict(self.cameras)
        return out

    def to_json(self) -> str:
        """The JSON text: two-space indent, lists of numbers or names on one line."""
        return _dump(self.to_dict(), 0) + "\n"


def oxe_action_encoding(action: cv.ActionConventions) -> str:
    """``EEF_POS`` (end-effector delta, 3-value rotation), ``EEF_R6`` (6-D rotation delta),
    ``JOINT_POS`` (joint delta), else :data:`NO_OXE_ENCODING`."""
    if action.kind == "ee_delta" and cv.is_determined(action.rotation):
        return "EEF_R6" if action.rotation == "rot6d" else "EEF_POS"
    if action.kind == "joint_delta":
        return "JOINT_POS"
    return NO_OXE_ENCODING


def oxe_state_encoding(state: cv.StateConventions, keys: CardKeys) -> str:
    """``POS_QUAT`` / ``POS_EULER`` (an end-effector state), ``JOINT`` (joints only), ``NONE``
    (no proprio), else :data:`NO_OXE_ENCODING`."""
    if state.size and keys.state:
        rotation = state.rotation
        if rotation in ("quat_xyzw", "quat_wxyz"):
            return "POS_QUAT"
        if isinstance(rotation, str) and rotation.startswith("euler_"):
            return "POS_EULER"
        return NO_OXE_ENCODING
    return "JOINT" if keys.joints else "NONE"


# ------------------------------------------------------------------------------------ layout
def _value(value: Any) -> Any:
    if isinstance(value, cv.Undetermined):
        return {"undetermined": value.reason}
    if isinstance(value, tuple):
        return list(value)
    return value


def _span(start: Any, width: int) -> Any:
    return _value(start) if not cv.is_determined(start) else [int(start), int(start) + width]


def _scaling(scaling: Any) -> dict[str, Any]:
    if not cv.is_determined(scaling):
        return {"scaling": _value(scaling)}
    assert isinstance(scaling, cv.Scaling)
    if scaling == cv.Scaling():
        return {}
    if len(set(scaling.scale)) == 1 and not any(scaling.offset):
        return {"scale": scaling.scale[0], "normalization": scaling.normalization}
    return {
        "scale": list(scaling.scale),
        "offset": list(scaling.offset),
        "normalization": scaling.normalization,
    }


def _rotation(rep: Any, unit: Any) -> dict[str, Any]:
    out: dict[str, Any] = {"representation": _value(rep)}
    if isinstance(rep, str) and rep.startswith("euler_"):
        _, order, axes = rep.split("_")
        out.update({"order": order, "axes": axes})
    if not cv.is_determined(rep) or has_angles(str(rep)):
        out["units"] = _value(unit)
    return out


def _gripper(g: cv.GripperEncoding, quantity: str) -> dict[str, Any] | None:
    if g.index is None:
        return None
    entry: dict[str, Any] = {"field": "gripper", "index": _span(g.index, 1), "quantity": quantity}
    entry.update({"mode": _value(g.mode), "range": _value(g.range), "polarity": _value(g.polarity)})
    return entry


def layout(conventions: cv.Conventions, keys: CardKeys) -> dict[str, list[dict[str, Any]]]:
    """The field-by-field description of ``conventions``: per vector, each field's ``index``
    ``[start, stop)``, absolute or delta, rotation representation and order, units, scale,
    frame, gripper range and polarity. Derived: a loaded card's ``layout`` must equal it."""
    s, a = conventions.state, conventions.action
    out: dict[str, list[dict[str, Any]]] = {}
    if s.size and keys.state:
        state: list[dict[str, Any]] = [
            {"field": "position", "index": _span(s.position_index, 3), "mode": "absolute",
             "units": _value(s.position_unit), "frame": "base"},
        ]  # fmt: skip
        size = ROTATION_SIZES.get(str(s.rotation), 0)
        rotation = {"field": "rotation", "index": _span(s.rotation_index, size), "mode": "absolute"}
        rotation.update(_rotation(s.rotation, s.rotation_unit))
        if str(s.rotation).startswith("quat_"):
            rotation["quat_sign"] = _value(s.quat_sign)
        state.append(rotation)
        grip = _gripper(s.gripper, "finger gap: closed + (open - closed) * width / 0.08 m")
        if grip is not None:
            state.append(grip)
        out["state"] = state
    action: list[dict[str, Any]] = []
    delta = a.kind in ("ee_delta", "joint_delta")
    if a.kind in ("ee_delta", "ee_absolute") or not cv.is_determined(a.kind):
        mode = {"ee_delta": "delta", "ee_absolute": "absolute"}.get(str(a.kind), _value(a.kind))
        translation: dict[str, Any] = {
            "field": "translation", "index": _span(a.translation_index, 3), "mode": mode,
            "units": _value(a.translation_unit),
        }  # fmt: skip
        if delta or not cv.is_determined(a.kind):
            translation["frame"] = _value(a.frame)
        translation.update(_scaling(a.translation_scaling))
        action.append(translation)
        size = ROTATION_SIZES.get(str(a.rotation), 0)
        rotation = {"field": "rotation", "index": _span(a.rotation_index, size), "mode": mode}
        rotation.update(_rotation(a.rotation, a.rotation_unit))
        if delta or not cv.is_determined(a.kind):
            rotation["frame"] = _value(a.frame)
        if size == 3:
            rotation.update(_scaling(a.rotation_scaling))
        action.append(rotation)
    else:
        kinds = {"joint_delta": "delta", "joint_absolute": "absolute", "joint_velocity": "velocity"}
        start = a.joints_index
        index: Any = _value(start)
        if isinstance(start, int):
            column = a.gripper.index
            after = isinstance(column, int) and column > start
            index = [start, column if after else a.size]
        action.append({"field": "joints", "index": index, "mode": kinds[str(a.kind)]})
    gripper_entry = _gripper(a.gripper, "commanded opening")
    if gripper_entry is not None:
        action.append(gripper_entry)
    out["action"] = action
    return out


def _dump(value: Any, depth: int) -> str:
    pad, inner = "  " * depth, "  " * (depth + 1)
    if isinstance(value, Mapping) and value:
        items = [f"{inner}{json.dumps(str(k))}: {_dump(v, depth + 1)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(value, list | tuple) and any(
        isinstance(v, Mapping | list | tuple) for v in value
    ):
        items = [f"{inner}{_dump(v, depth + 1)}" for v in value]
        return "[\n" + ",\n".join(items) + "\n" + pad + "]"
    return json.dumps(list(value) if isinstance(value, tuple) else value)


__all__ = [
    "CARD_FILE",
    "NO_OXE_ENCODING",
    "OXE_ACTION_ENCODINGS",
    "OXE_STATE_ENCODINGS",
    "SCHEMA",
    "SCHEMA_VERSION",
    "CardError",
    "CardKeys",
    "EmbodimentCard",
    "RobotIdentity",
    "layout",
    "oxe_action_encoding",
    "oxe_state_encoding",
]
