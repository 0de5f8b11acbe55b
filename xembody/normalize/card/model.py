"""The embodiment card's data model: the vocabulary of conventions and the card's dataclasses.

Each dataclass's ``to_dict`` writes its part of the JSON document; :mod:`.parse` reads and
validates it. The vocabulary (representations, Euler orders, frames, units, gripper quantities and
polarities) is the one every card uses, xdemo's own (:mod:`.xdemo`) and the audit's alike.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from xembody.errors import ConfigError

#: ``schema`` of every card; ``schema_version`` is :data:`SCHEMA_VERSION`.
SCHEMA = "xembody/embodiment-card"
SCHEMA_VERSION = 1
#: The card's file name in a build's version directory and in exports.
CARD_FILE = "embodiment.json"
#: The value of a convention the data (or the card's author) cannot tell.
UNDETERMINED = "undetermined"
#: OXE's encodings (Octo ``octo/data/oxe/oxe_dataset_configs.py`` ``ProprioEncoding`` /
#: ``ActionEncoding``; OpenVLA ``prismatic/vla/datasets/rlds/oxe/configs.py`` ``StateEncoding``,
#: which has the same values): name -> the IntEnum value.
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
ACTION_KINDS = ("ee_delta", "ee_absolute", "joint_delta", "joint_absolute", "joint_velocity")
LENGTH_UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001}
ANGLE_UNITS: dict[str, float] = {"rad": 1.0, "deg": math.pi / 180.0}
#: Rotation representations and how many numbers each takes.
ROTATION_SIZES: dict[str, int] = {
    "quat_xyzw": 4,
    "quat_wxyz": 4,
    "euler": 3,
    "rotvec": 3,
    "rot6d": 6,
    "matrix": 9,
}
#: The 12 Euler sequences (6 Tait-Bryan, 6 proper), lowercase; ``axes`` says extrinsic/intrinsic.
EULER_ORDERS = ("xyz", "xzy", "yxz", "yzx", "zxy", "zyx", "xyx", "xzx", "yxy", "yzy", "zxz", "zyz")
EULER_AXES = ("extrinsic", "intrinsic")
#: Delta frames: ``base`` = ``R[t+1] R[t]^T`` and ``p[t+1] - p[t]``; ``tool`` = ``R[t]^T R[t+1]``
#: and ``R[t]^T (p[t+1] - p[t])``.
FRAMES = ("base", "tool")
GRIPPER_QUANTITIES = ("opening", "width", "joint")
GRIPPER_MODES = ("absolute", "toggle", "delta")
POLARITIES = ("high_is_open", "high_is_closed")
NORMALIZATIONS = ("mean_std", "bounds")


class CardError(ConfigError):
    """An embodiment card is unreadable or invalid (names the file and the field)."""


def _undetermined(value: Any) -> bool:
    return isinstance(value, str) and value == UNDETERMINED


@dataclass(frozen=True)
class Normalization:
    """How a field's stored numbers were normalized from its physical values (in its units).

    ``mean_std``: ``stored = (x - mean) / std``; ``bounds``: ``stored = 2 (x - low) / (high -
    low) - 1`` (``[low, high]`` -> ``[-1, 1]``). One number per column of the field.
    """

    type: str
    mean: tuple[float, ...] = ()
    std: tuple[float, ...] = ()
    low: tuple[float, ...] = ()
    high: tuple[float, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        if self.type == "mean_std":
            return {"type": self.type, "mean": list(self.mean), "std": list(self.std)}
        return {"type": self.type, "low": list(self.low), "high": list(self.high)}


@dataclass(frozen=True)
class Slot:
    """Where a field's numbers are: feature ``key`` columns ``index = [start, stop)``."""

    key: str
    index: tuple[int, int]

    @property
    def size(self) -> int:
        return self.index[1] - self.index[0]


def _slot_dict(slot: Slot, default_key: str | None) -> dict[str, Any]:
    out: dict[str, Any] = {} if slot.key == default_key else {"key": slot.key}
    out["index"] = list(slot.index)
    return out


@dataclass(frozen=True)
class PositionField:
    """End-effector position (state: absolute; action: per ``mode``) in ``units``.

    ``frame``: the frame a delta is expressed in (``base`` or ``tool``; an absolute position is in
    the base frame). ``scale``: stored = value / scale (``0.05``: 0.05 m -> 1.0), or
    ``normalization``; ``clip``: the stored range the values were clipped to (None: not clipped).
    """

    slot: Slot
    units: str = "m"
    mode: str = "absolute"
    frame: str = "base"
    scale: float | str | None = None
    normalization: Normalization | str | None = None
    clip: tuple[float, float] | None = None
    description: str = ""

    def to_dict(self, default_key: str | None) -> dict[str, Any]:
        out = _slot_dict(self.slot, default_key)
        out.update({"mode": self.mode, "units": self.units, "frame": self.frame})
        _scaling_dict(out, self.scale, self.normalization, self.clip)
        if self.description:
            out["description"] = self.description
        return out


@dataclass(frozen=True)
class RotationField:
    """End-effector orientation (state: absolute) or rotation delta (action).

    ``representation``: :data:`ROTATION_SIZES`; Euler angles also have ``order``
    (:data:`EULER_ORDERS`) and ``axes`` (``extrinsic`` / ``intrinsic``); angles (Euler, rotation
    vector) have ``units`` (``rad`` / ``deg``). ``frame``: a delta's frame (:data:`FRAMES`).
    """

    slot: Slot
    representation: str
    order: str | None = None
    axes: str | None = None
    units: str | None = None
    mode: str = "absolute"
    frame: str = "base"
    scale: float | str | None = None
    normalization: Normalization | str | None = None
    clip: tuple[float, float] | None = None
    description: str = ""

    def to_dict(self, default_key: str | None) -> dict[str, Any]:
        out = _slot_dict(self.slot, default_key)
        out.update({"mode": self.mode, "representation": self.representation})
        if self.order is not None:
            out["order"] = self.order
        if self.axes is not None:
            out["axes"] = self.axes
        if self.units is not None:
            out["units"] = self.units
        out["frame"] = self.frame
        _scaling_dict(out, self.scale, self.normalization, self.clip)
        if self.description:
            out["description"] = self.description
        return out


@dataclass(frozen=True)
class GripperField:
    """The gripper: ``quantity`` (``opening``: a command or state on an open/closed scale,
    ``width``: the finger gap, ``joint``: a gripper joint), ``range = (low, high)`` of its values
    with ``polarity`` saying which end is open, ``mode`` (``absolute`` target, ``toggle``,
    ``delta``) and ``units`` (``m``/``mm`` for a width, ``rad``/``m`` for a joint, None for an
    opening)."""

    slot: Slot
    quantity: str = "opening"
    range: tuple[float, float] | str = (0.0, 1.0)
    polarity: str = "high_is_open"
    mode: str = "absolute"
    units: str | None = None
    description: str = ""

    def to_dict(self, default_key: str | None) -> dict[str, Any]:
        out = _slot_dict(self.slot, default_key)
        out.update(
            {
                "quantity": self.quantity,
                "mode": self.mode,
                "range": self.range if isinstance(self.range, str) else list(self.range),
                "polarity": self.polarity,
            }
        )
        if self.units is not None:
            out["units"] = self.units
        if self.description:
            out["description"] = self.description
        return out

    @property
    def open_value(self) -> float | None:
        """The value meaning fully open (None where range or polarity is undetermined)."""
        if isinstance(self.range, str) or self.polarity == UNDETERMINED:
            return None
        return self.range[1] if self.polarity == "high_is_open" else self.range[0]

    @property
    def closed_value(self) -> float | None:
        """The value meaning fully closed (None where range or polarity is undetermined)."""
        if isinstance(self.range, str) or self.polarity == UNDETERMINED:
            return None
        return self.range[0] if self.polarity == "high_is_open" else self.range[1]


@dataclass(frozen=True)
class JointsField:
    """Joint positions (state) or joint commands (action): ``names`` of the columns in order
    (``()``: not named; the robot's order), ``units`` ``rad`` or ``deg``, optional ``mask_key``
    (a pooled build's per-step mask of the real, unpadded columns)."""

    slot: Slot
    names: tuple[str, ...] | str = ()
    units: str = "rad"
    mask_key: str | None = None
    scale: float | str | None = None
    normalization: Normalization | str | None = None
    description: str = ""

    def to_dict(self, default_key: str | None) -> dict[str, Any]:
        out = _slot_dict(self.slot, default_key)
        out["units"] = self.units
        if self.names:
            out["names"] = self.names if isinstance(self.names, str) else list(self.names)
        if self.mask_key is not None:
            out["mask_key"] = self.mask_key
        _scaling_dict(out, self.scale, self.normalization, None)
        if self.description:
            out["description"] = self.description
        return out


def _scaling_dict(
    out: dict[str, Any],
    scale: float | str | None,
    normalization: Normalization | str | None,
    clip: tuple[float, float] | None,
) -> None:
    if scale is not None:
        out["scale"] = scale
    if normalization is not None:
        out["normalization"] = (
            normalization if isinstance(normalization, str) else normalization.to_dict()
        )
    if clip is not None:
        out["clip"] = list(clip)


@dataclass(frozen=True)
class StateSpec:
    """The end-effector state: ``position``, ``rotation``, ``gripper`` (each optional) of the
    TCP (or, with ``frames.T_ee_tcp``, of another end-effector point) in the base frame."""

    key: str | None
    size: int | None
    position: PositionField | None = None
    rotation: RotationField | None = None
    gripper: GripperField | None = None
    description: str = ""

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.key is not None:
            out["key"] = self.key
        if self.size is not None:
            out["size"] = self.size
        if self.description:
            out["description"] = self.description
        fields: dict[str, Any] = {}
        for name in ("position", "rotation", "gripper"):
            piece = getattr(self, name)
            if piece is not None:
                fields[name] = piece.to_dict(self.key)
        out["fields"] = fields
        return out


@dataclass(frozen=True)
class ActionSpec:
    """The action: ``kind`` (:data:`ACTION_KINDS`), ``lag`` (action ``t`` is reached at state
    ``t + lag``; xdemo: 1) and its fields (``translation``/``rotation`` for end-effector kinds,
    ``joints`` for joint kinds, ``gripper``)."""

    key: str | None
    size: int | None
    kind: str
    lag: int | str = 1
    translation: PositionField | None = None
    rotation: RotationField | None = None
    joints: JointsField | None = None
    gripper: GripperField | None = None
    description: str = ""

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.key is not None:
            out["key"] = self.key
        if self.size is not None:
            out["size"] = self.size
        out.update({"kind": self.kind, "lag": self.lag})
        if self.description:
            out["description"] = self.description
        fields: dict[str, Any] = {}
        for name in ("translation", "rotation", "joints", "gripper"):
            piece = getattr(self, name)
            if piece is not None:
                fields[name] = piece.to_dict(self.key)
        out["fields"] = fields
        return out


@dataclass(frozen=True)
class RobotIdentity:
    """A robot the data was recorded on: its registry ``name`` and, where known, the URDF
    (``urdf``: the registry's reference, ``urdf_sha256`` of the file's bytes), the links, the
    joints in order and the two fixed transforms of docs/conventions.md ("Frames")."""

    name: str
    urdf: str | None = None
    urdf_sha256: str | None = None
    base_link: str | None = None
    ee_link: str | None = None
    joint_names: tuple[str, ...] = ()
    T_canonical_urdfbase: Any = None  # xembody.robots.transforms.Transform
    T_ee_tcp: Any = None
    gripper_width_range: tuple[float, float] | None = None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name}
        for key in ("urdf", "urdf_sha256", "base_link", "ee_link"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        if self.joint_names:
            out["joint_names"] = list(self.joint_names)
        for key in ("T_canonical_urdfbase", "T_ee_tcp"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key).to_dict()
        if self.gripper_width_range is not None:
            out["gripper_width_range"] = list(self.gripper_width_range)
        return out


@dataclass(frozen=True)
class Frames:
    """The data's frames against xembody's canonical ones (docs/conventions.md, "Frames").

    ``T_canonical_base``: the pose of the data's base frame in the canonical base frame
    (identity: the data is in the canonical frame); ``T_ee_tcp``: the TCP in the frame of the
    end-effector point the data's poses describe (identity: they describe the TCP). ``None`` in
    a loaded card where the card says ``"undetermined"``.
    """

    base: str = ""
    tcp: str = ""
    T_canonical_base: Any = None  # Transform | None (undetermined)
    T_ee_tcp: Any = None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.base:
            out["base"] = self.base
        if self.tcp:
            out["tcp"] = self.tcp
        for key in ("T_canonical_base", "T_ee_tcp"):
            value = getattr(self, key)
            out[key] = UNDETERMINED if value is None else value.to_dict()
        return out


@dataclass(frozen=True)
class EmbodimentCard:
    """One card (module docstring); :meth:`to_dict` is the JSON document.

    ``reasons``: why a field is undetermined (``{"action.rotation.order": "the rotations never
    leave one axis"}``), by the field's dotted path.
    """

    name: str
    action: ActionSpec
    state: StateSpec | None = None
    joints: JointsField | None = None
    timestamps: str | None = None
    control_hz: float | str = UNDETERMINED
    robots: tuple[RobotIdentity, ...] = ()
    frames: Frames = field(default_factory=Frames)
    cameras: Mapping[str, str] = field(default_factory=dict)
    description: str = ""
    reasons: Mapping[str, str] = field(default_factory=dict)

    # ----------------------------------------------------------------- OXE encodings
    @property
    def oxe_action_encoding(self) -> str:
        """OXE's ``action_encoding`` name (``EEF_POS``, ``EEF_R6``, ``JOINT_POS``) or
        ``undetermined`` (an action OXE has no encoding for: an absolute pose, velocities)."""
        kind = self.action.kind
        if kind == "ee_delta":
            rot = self.action.rotation
            if rot is not None and rot.representation == "rot6d":
                return "EEF_R6"
            return "EEF_POS"
        if kind == "joint_delta":
            return "JOINT_POS"
        return UNDETERMINED

    @property
    def oxe_state_encoding(self) -> str:
        """OXE's ``state_encoding`` (Octo: ``proprio_encoding``) name."""
        state = self.state
        if state is not None and state.position is not None and state.rotation is not None:
            rep = state.rotation.representation
            if rep in ("quat_xyzw", "quat_wxyz"):
                return "POS_QUAT"
            if rep == "euler":
                return "POS_EULER"
            return UNDETERMINED
        if self.joints is not None:
            return "JOINT"
        return "NONE"

    def undetermined(self) -> tuple[str, ...]:
        """Dotted paths of every field the card leaves undetermined."""
        return tuple(sorted(_undetermined_paths(self.to_dict())))

    # ----------------------------------------------------------------- (de)serialization
    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "schema": SCHEMA,
            "schema_version": SCHEMA_VERSION,
            "name": self.name,
        }
        if self.description:
            out["description"] = self.description
        action_encoding, state_encoding = self.oxe_action_encoding, self.oxe_state_encoding
        out["oxe"] = {
            "action_encoding": action_encoding,
            "action_encoding_value": OXE_ACTION_ENCODINGS.get(action_encoding),
            "state_encoding": state_encoding,
            "state_encoding_value": OXE_STATE_ENCODINGS.get(state_encoding),
        }
        out["control_hz"] = self.control_hz
        out["robots"] = [r.to_dict() for r in self.robots]
        out["frames"] = self.frames.to_dict()
        out["state"] = None if self.state is None else self.state.to_dict()
        out["action"] = self.action.to_dict()
        out["joints"] = None if self.joints is None else self.joints.to_dict(None)
        out["timestamps"] = self.timestamps
        if self.cameras:
            out["cameras"] = dict(self.cameras)
        if self.reasons:
            out["reasons"] = dict(self.reasons)
        return out

    def to_json(self) -> str:
        """The JSON text: two-space indent, lists of numbers or names on one line."""
        return _dump(self.to_dict(), 0) + "\n"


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


def _undetermined_paths(value: Any, path: str = "") -> list[str]:
    if _undetermined(value):
        return [path]
    if isinstance(value, Mapping):
        if path == "reasons":
            return []
        return [
            p
            for k, v in value.items()
            for p in _undetermined_paths(v, f"{path}.{k}" if path else k)
        ]
    return []


__all__ = [
    "ACTION_KINDS",
    "ANGLE_UNITS",
    "CARD_FILE",
    "EULER_AXES",
    "EULER_ORDERS",
    "FRAMES",
    "GRIPPER_MODES",
    "GRIPPER_QUANTITIES",
    "LENGTH_UNITS",
    "NORMALIZATIONS",
    "OXE_ACTION_ENCODINGS",
    "OXE_STATE_ENCODINGS",
    "POLARITIES",
    "ROTATION_SIZES",
    "SCHEMA",
    "SCHEMA_VERSION",
    "UNDETERMINED",
    "ActionSpec",
    "CardError",
    "EmbodimentCard",
    "Frames",
    "GripperField",
    "JointsField",
    "Normalization",
    "PositionField",
    "RobotIdentity",
    "RotationField",
    "Slot",
    "StateSpec",
]
