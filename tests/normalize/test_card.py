"""The embodiment card (``embodiment.json``): round trip, xdemo's own card, every field validated."""

from __future__ import annotations

import copy
import hashlib
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from xembody.errors import ConfigError
from xembody.normalize.card import (
    CARD_FILE,
    NO_OXE_ENCODING,
    CardError,
    CardKeys,
    EmbodimentCard,
    card_from_dict,
    load_card,
    read_card,
    write_card,
    xdemo_card,
)
from xembody.normalize.conventions import (
    ActionConventions,
    Conventions,
    GripperEncoding,
    StateConventions,
    Undetermined,
)
from xembody.robots.registry import load_registry


@pytest.fixture(scope="module")
def registry():
    return load_registry()


@pytest.fixture(scope="module")
def panda_card(registry) -> EmbodimentCard:
    return xdemo_card([registry["panda"]], "xdemo/panda")


def _doc(card: EmbodimentCard) -> dict[str, Any]:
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
    assert doc["conventions"]["control_hz"] == registry["panda"].control_hz
    robot = doc["robots"][0]
    assert (
        robot["urdf_sha256"] == hashlib.sha256(registry["panda"].urdf_path.read_bytes()).hexdigest()
    )
    assert robot["joint_names"] == list(registry["panda"].joint_names)
    assert doc["keys"]["state"] == ["observation/state"]
    assert doc["keys"]["joints"] == "observation/joint_state"
    # the field-by-field description
    translation, rotation, gripper = doc["layout"]["action"]
    assert translation == {
        "field": "translation",
        "index": [0, 3],
        "mode": "delta",
        "units": "m",
        "frame": "base",
        "scale": 0.05,
        "normalization": "fixed",
    }
    assert (rotation["index"], rotation["order"], rotation["axes"], rotation["units"]) == (
        [3, 6],
        "xyz",
        "extrinsic",
        "rad",
    )
    assert (rotation["frame"], rotation["scale"]) == ("base", 0.5)
    assert (gripper["index"], gripper["range"], gripper["polarity"], gripper["mode"]) == (
        [6, 7],
        [0.0, 1.0],
        "open_high",
        "absolute",
    )
    position, quaternion, width = doc["layout"]["state"]
    assert (position["index"], quaternion["index"], width["index"]) == ([0, 3], [3, 7], [7, 8])
    assert quaternion["representation"] == "quat_xyzw"
    assert panda_card.undetermined() == {}
    # the stored action of xdemo: the vocabulary's own xdemo conventions
    assert replace(panda_card.conventions, control_hz=20.0) == Conventions.xdemo()


def test_every_key_round_trips(panda_card) -> None:
    keys = CardKeys(
        state=("observation/base_pose_tool_reached", "observation/gripper_closed"),
        action=("action/world_vector", "action/rotation_delta"),
        joints="observation/joint_state",
        joints_mask="observation/joint_state_mask",
        gripper_joints="observation/gripper_qpos",
        timestamps="observation/timestamp",
        object_state="observation/object_state",
    )
    card = replace(panda_card, keys=keys)
    assert read_card(card.to_json()) == card


def test_pooled_card_names_every_robot_and_the_mask(registry) -> None:
    card = xdemo_card([registry[n] for n in ("panda", "ur5e")], "xdemo/all", cameras=())
    assert [r.name for r in card.robots] == ["panda", "ur5e"]
    assert card.keys.joints_mask == "observation/joint_state_mask"
    assert card.cameras == {}
    assert read_card(card.to_json()) == card


def _set(doc: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    node: Any = doc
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
        ("nmae", "x", r"field 'nmae': unknown key; .*did you mean 'name'"),
        ("conventions", _DELETE, r"field 'conventions': missing"),
        ("conventions.control_hz", -5, r"field 'conventions.control_hz'"),
        (
            "conventions.action.rotation",
            "euler_xzz_intrinsic",
            r"field 'conventions.action.rotation': expected one of",
        ),
        ("conventions.action.rotation_unit", "grad", r"'conventions.action.rotation_unit'"),
        ("conventions.action.translation_unit", "inch", r"'conventions.action.translation_unit'"),
        ("conventions.action.frame", "world", r"'conventions.action.frame'"),
        ("conventions.action.gripper.polarity", "up", r"'conventions.action.gripper.polarity'"),
        ("conventions.action.gripper.index", 9, r"'conventions.action.gripper.index'"),
        ("conventions.action.kind", "ee_velocity", r"'conventions.action.kind'"),
        ("conventions.action.lag", -1, r"'conventions.action.lag'"),
        ("conventions.state.rotaton", "quat_xyzw", r"'conventions.state.rotaton': unknown field"),
        ("robots.0.urdf_sha256", "abc", r"'robots\[0\].urdf_sha256': expected 64 lowercase hex"),
        ("robots.0.T_ee_tcp", {"translation": [0, 0]}, r"'robots\[0\].T_ee_tcp'"),
        ("keys.action", [], r"'keys.action': expected at least one key"),
        ("keys.stat", ["x"], r"'keys.stat': unknown key.*did you mean 'state'"),
        ("oxe.state_encoding", "POS_EULER", r"'oxe.state_encoding': 'POS_EULER' does not match"),
        ("layout.action.1.units", "deg", r"'layout.action\[1\].units': units is 'deg', the conv"),
    ],
)
def test_every_field_is_validated(panda_card, path: str, value: Any, match: str) -> None:
    doc = _set(_doc(panda_card), path, value)
    with pytest.raises(CardError, match=match):
        card_from_dict(doc, "my_card.json")
    with pytest.raises(CardError, match=r"^my_card\.json, field "):
        card_from_dict(doc, "my_card.json")


def test_a_hand_edit_of_the_conventions_needs_the_derived_blocks_dropped(panda_card) -> None:
    doc = _doc(panda_card)
    doc["conventions"]["action"]["rotation_unit"] = "deg"
    with pytest.raises(CardError, match=r"'layout.action\[1\].units'.*delete 'layout'"):
        card_from_dict(doc, "my_card.json")
    del doc["layout"]
    card = card_from_dict(doc, "my_card.json")
    assert card.conventions.action.rotation_unit == "deg"


def test_errors_name_the_file(tmp_path: Path) -> None:
    path = tmp_path / "card.json"
    path.write_text("{not json")
    with pytest.raises(CardError, match=rf"^{path}: not JSON"):
        load_card(path)
    with pytest.raises(CardError, match="card not found"):
        load_card(tmp_path / "missing.json")
    assert issubclass(CardError, ConfigError)  # and so ValueError


def test_write_refuses_an_invalid_card_and_keeps_the_old_file(tmp_path: Path, panda_card) -> None:
    path = write_card(panda_card, tmp_path / CARD_FILE)
    before = path.read_bytes()
    bad = replace(panda_card, keys=CardKeys(action=()))
    with pytest.raises(CardError, match=r"keys\.action"):
        write_card(bad, path)
    assert path.read_bytes() == before


def test_undetermined_fields_round_trip(panda_card) -> None:
    why = "the rotations never leave one axis"
    conventions = replace(
        panda_card.conventions,
        action=replace(panda_card.conventions.action, rotation=Undetermined(why)),
        control_hz=Undetermined("no timestamps"),
    )
    card = replace(panda_card, conventions=conventions)
    assert card.undetermined() == {
        "conventions.action.rotation": why,
        "conventions.control_hz": "no timestamps",
    }
    assert card.oxe_action_encoding == NO_OXE_ENCODING
    assert read_card(card.to_json()) == card


def test_a_foreign_card_libero_like() -> None:
    """LIBERO-like: axis-angle state, -1 = open gripper action; OXE names what it can."""
    conventions = Conventions(
        state=StateConventions(
            size=8, rotation="rotvec", gripper=GripperEncoding(6, (0.0, 0.04), "open_high")
        ),
        action=ActionConventions(
            rotation="rotvec", gripper=GripperEncoding(6, (-1.0, 1.0), "closed_high")
        ),
    )
    card = EmbodimentCard(
        "libero_copy", conventions, CardKeys(state=("observation/state",), action=("action",))
    )
    assert card.oxe_action_encoding == "EEF_POS"
    assert card.oxe_state_encoding == NO_OXE_ENCODING  # OXE has no rotation-vector proprio
    again = read_card(card.to_json(), "libero.json")
    assert again == card
    grip = again.to_dict()["layout"]["action"][2]
    assert (grip["range"], grip["polarity"]) == ([-1.0, 1.0], "closed_high")


def test_card_set_writes_the_fields_and_refuses_a_bad_one_untouched(
    tmp_path: Path, panda_card, capsys: pytest.CaptureFixture[str]
) -> None:
    from xembody.cli import main
    from xembody.robots.transforms import IDENTITY

    path = write_card(panda_card, tmp_path / CARD_FILE)
    argv = ["card", "set", str(path), "conventions.action.rotation_unit=deg",
            "conventions.state.base=identity", 'keys.object_state="obs/objects"']  # fmt: skip
    assert main(argv) == 0
    assert capsys.readouterr().out == f"wrote {path}\n"
    card = load_card(path)  # the derived blocks written again from the new conventions
    assert card.conventions.action.rotation_unit == "deg"
    assert card.conventions.state.base == IDENTITY
    assert card.keys.object_state == "obs/objects"
    before = path.read_bytes()
    for assignment, words in (
        ("conventions.nothing.x=1", f"{path}, field 'conventions.nothing.x': no 'nothing'"),
        ("conventions.action.rotation_unit=furlong", "rotation_unit"),
        ("no_equals_sign", "expected FIELD=VALUE"),
    ):
        assert main(["card", "set", str(path), assignment]) == 2
        assert words in capsys.readouterr().err, assignment
        assert path.read_bytes() == before
    assert main(["card", "set", str(tmp_path / "missing.json"), "keys.object_state=x"]) == 2
    assert "missing.json: card not found" in capsys.readouterr().err
