"""The embodiment card (``embodiment.json``): round trip, xdemo's own card, every field validated."""

from __future__ import annotations

import copy
import hashlib
import json
from pathlib import Path
from typing import Any

import pytest

from xembody.errors import ConfigError
from xembody.normalize.card import (
    CARD_FILE,
    UNDETERMINED,
    CardError,
    card_from_dict,
    load_card,
    read_card,
    write_card,
    xdemo_card,
)
from xembody.robots.registry import load_registry


@pytest.fixture(scope="module")
def registry():
    return load_registry()


@pytest.fixture(scope="module")
def panda_card(registry):
    return xdemo_card([registry["panda"]], "xdemo/panda")


def _doc(card) -> dict[str, Any]:
    return copy.deepcopy(card.to_dict())


def test_round_trip_through_a_file(tmp_path: Path, panda_card) -> None:
    path = write_card(panda_card, tmp_path / CARD_FILE)
    assert load_card(path) == panda_card
    assert json.loads(path.read_text())["schema_version"] == 1


def test_xdemo_card_states_the_conventions(registry, panda_card) -> None:
    doc = panda_card.to_dict()
    assert doc["oxe"] == {
        "action_encoding": "EEF_POS",
        "action_encoding_value": 1,
        "state_encoding": "POS_QUAT",
        "state_encoding_value": 2,
    }
    assert doc["control_hz"] == registry["panda"].control_hz
    robot = doc["robots"][0]
    data = registry["panda"].urdf_path.read_bytes()
    assert robot["urdf_sha256"] == hashlib.sha256(data).hexdigest()
    assert robot["joint_names"] == list(registry["panda"].joint_names)
    rot = doc["action"]["fields"]["rotation"]
    assert (rot["representation"], rot["order"], rot["axes"], rot["units"], rot["frame"]) == (
        "euler",
        "xyz",
        "extrinsic",
        "rad",
        "base",
    )
    assert rot["index"] == [3, 6] and rot["scale"] == 0.5
    grip = doc["action"]["fields"]["gripper"]
    assert (grip["range"], grip["polarity"], grip["mode"]) == (
        [0.0, 1.0],
        "high_is_open",
        "absolute",
    )
    assert doc["state"]["fields"]["rotation"]["representation"] == "quat_xyzw"
    assert doc["joints"]["index"] == [0, registry["panda"].dof]
    assert panda_card.undetermined() == ()


def test_pooled_card_pads_the_joints(registry) -> None:
    configs = [registry[n] for n in ("panda", "ur5e")]
    card = xdemo_card(configs, "xdemo/all")
    assert [r.name for r in card.robots] == ["panda", "ur5e"]
    assert card.joints is not None
    assert card.joints.mask_key == "observation/joint_state_mask"
    assert card.joints.slot.index == (0, max(c.dof for c in configs))
    assert read_card(card.to_json()) == card


def _set(doc: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    node = doc
    keys = path.split(".")
    for key in keys[:-1]:
        node = node[int(key)] if key.isdigit() else node[key]
    if value is _DELETE:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return doc


_DELETE = object()


@pytest.mark.parametrize(
    ("path", "value", "match"),
    [
        ("schema_version", 2, r"field 'schema_version': this xembody reads version 1"),
        ("schema", "other", r"field 'schema': expected 'xembody/embodiment-card'"),
        ("control_hz", -5, r"field 'control_hz': expected a positive finite number"),
        (
            "action.fields.rotation.order",
            "xzz",
            r"field 'action.fields.rotation.order': expected one of .*found 'xzz'",
        ),
        ("action.fields.rotation.axes", "inward", r"'action.fields.rotation.axes'"),
        (
            "action.fields.rotation.representation",
            "quat_xyzw",
            r"'action.fields.rotation.index': representation 'quat_xyzw' has 4 columns",
        ),
        ("action.fields.rotation.units", "grad", r"'action.fields.rotation.units'.*'rad'"),
        ("action.fields.translation.units", "inch", r"'action.fields.translation.units'"),
        ("action.fields.translation.frame", "world", r"'action.fields.translation.frame'"),
        ("action.fields.translation.index", [2, 1], r"expected \[start, stop\)"),
        (
            "action.fields.translation.index",
            [2, 5],
            r"'action.fields.rotation.index': \[3, 6\] overlaps field 'translation'",
        ),
        ("action.fields.gripper.index", [7, 8], r"runs past the block's size 7"),
        ("action.fields.gripper.polarity", "up", r"'action.fields.gripper.polarity'"),
        ("action.fields.gripper.range", [1, 0], r"low < high"),
        ("action.kind", "ee_velocity", r"'action.kind'.*did you mean"),
        ("action.lag", -1, r"'action.lag': expected an integer >= 0"),
        ("action.fields.rotation.scale", 0, r"'action.fields.rotation.scale'"),
        (
            "action.fields.rotation.normalization",
            {"type": "mean_std", "mean": [0, 0, 0], "std": [1, 1, 1]},
            r"give scale or normalization, not both",
        ),
        (
            "action.fields.rotation.oder",
            "xyz",
            r"'action.fields.rotation.oder': unknown key.*'order'",
        ),
        ("robots.0.urdf_sha256", "abc", r"'robots\[0\].urdf_sha256': expected 64 lowercase hex"),
        (
            "state.fields.rotation.units",
            "rad",
            r"'state.fields.rotation.units': a quat_xyzw has no",
        ),
        ("oxe.state_encoding", "POS_EULER", r"'oxe.state_encoding': 'POS_EULER' does not match"),
        ("frames.T_ee_tcp", {"translation": [0, 0]}, r"'frames.T_ee_tcp'"),
        ("action.fields.rotation.order", _DELETE, r"'action.fields.rotation.order': missing"),
    ],
)
def test_every_field_is_validated(panda_card, path: str, value: Any, match: str) -> None:
    doc = _set(_doc(panda_card), path, value)
    with pytest.raises(CardError, match=match):
        card_from_dict(doc, "my_card.json")
    with pytest.raises(CardError, match=r"^my_card\.json, field "):
        card_from_dict(doc, "my_card.json")


def test_errors_name_the_file(tmp_path: Path, panda_card) -> None:
    path = tmp_path / "card.json"
    path.write_text("{not json")
    with pytest.raises(CardError, match=rf"^{path}: not JSON"):
        load_card(path)
    with pytest.raises(CardError, match="card not found"):
        load_card(tmp_path / "missing.json")
    assert issubclass(CardError, ConfigError)  # and so ValueError


def test_write_refuses_an_invalid_card_and_keeps_the_old_file(tmp_path: Path, panda_card) -> None:
    from dataclasses import replace

    path = write_card(panda_card, tmp_path / CARD_FILE)
    before = path.read_bytes()
    bad = replace(panda_card, control_hz=float("nan"))
    with pytest.raises(CardError, match="control_hz"):
        write_card(bad, path)
    assert path.read_bytes() == before


def test_undetermined_fields_are_listed(panda_card) -> None:
    doc = _doc(panda_card)
    doc["action"]["fields"]["rotation"]["order"] = UNDETERMINED
    doc["action"]["fields"]["gripper"]["polarity"] = UNDETERMINED
    doc["control_hz"] = UNDETERMINED
    doc["reasons"] = {"action.fields.rotation.order": "the rotations never leave one axis"}
    card = card_from_dict(doc)
    assert card.undetermined() == (
        "action.fields.gripper.polarity",
        "action.fields.rotation.order",
        "control_hz",
    )
    assert card.action.gripper is not None and card.action.gripper.open_value is None
    assert read_card(card.to_json()) == card


def test_a_foreign_card_by_hand() -> None:
    """A card as a user writes it for a LIBERO-like dataset: Euler state, -1 = open gripper."""
    doc = {
        "schema": "xembody/embodiment-card",
        "schema_version": 1,
        "name": "my_libero_copy",
        "control_hz": 20,
        "state": {
            "key": "observation/state",
            "size": 8,
            "fields": {
                "position": {"index": [0, 3], "units": "m"},
                "rotation": {
                    "index": [3, 6],
                    "representation": "rotvec",
                    "units": "rad",
                },
                "gripper": {"index": [6, 7], "quantity": "joint", "units": "m", "range": [0, 0.04]},
            },
        },
        "action": {
            "key": "action",
            "size": 7,
            "kind": "ee_delta",
            "fields": {
                "translation": {"index": [0, 3], "units": "m", "scale": 0.0125},
                "rotation": {
                    "index": [3, 6],
                    "representation": "rotvec",
                    "units": "rad",
                    "frame": "base",
                },
                "gripper": {"index": [6, 7], "range": [-1, 1], "polarity": "high_is_closed"},
            },
        },
    }
    card = card_from_dict(doc, "libero.json")
    assert card.oxe_action_encoding == "EEF_POS"
    assert card.oxe_state_encoding == UNDETERMINED  # OXE has no rotation-vector proprio
    assert card.action.gripper is not None
    assert (card.action.gripper.open_value, card.action.gripper.closed_value) == (-1.0, 1.0)
    assert card.frames.T_canonical_base is None  # not stated: undetermined
    assert "frames.T_canonical_base" in card.undetermined()
