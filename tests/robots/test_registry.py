"""Registry files: validation as a whole (every problem at once), round trips, fuzzing."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from xembody.errors import RegistryError, UnknownEmbodimentError, XEmbodyError
from xembody.robots import registry
from xembody.robots.registry import (
    format_registry_json,
    load_registry,
    parse_registry_text,
    read_registry_file,
    registry_to_json,
)

BAD = Path(__file__).parent / "bad_inputs"
VALID = BAD / "registry_valid.json"


def test_valid_registry_loads_and_resolves_relative_urdf() -> None:
    configs = read_registry_file(VALID)
    assert list(configs) == ["toy6"]
    toy = configs["toy6"]
    assert toy.dof == 6 and toy.gripper.joint_names == ("finger_joint",)
    assert toy.urdf_path == (BAD / "good_arm.urdf").resolve()


@pytest.mark.parametrize(
    ("name", "match"),
    [
        (
            "registry_not_json.json",
            r"registry_not_json\.json: not valid JSON \(line 1, column 64: Expecting property name",
        ),
        (
            "registry_wrong_schema.json",
            r"registry_wrong_schema\.json: field 'schema': expected version 1, found 2$",
        ),
        (
            "registry_duplicate_names.json",
            r"registry_duplicate_names\.json: duplicate name 'toy6' in the registry",
        ),
        (
            "registry_missing_field.json",
            r"registry_missing_field\.json: entry 'toy6', field 'ee_link': missing \(required\)$",
        ),
        (
            "registry_oxe_name.json",
            r"registry_oxe_name\.json: entry 'bridge': name collides with an Open X-Embodiment",
        ),
    ],
)
def test_corpus_errors_are_one_line(name: str, match: str) -> None:
    with pytest.raises(RegistryError, match=match) as info:
        read_registry_file(BAD / name)
    assert "\n" not in str(info.value)


def test_every_problem_is_reported_at_once() -> None:
    with pytest.raises(RegistryError) as info:
        read_registry_file(BAD / "registry_three_problems.json")
    lines = str(info.value).splitlines()
    assert lines[0].endswith("registry_three_problems.json: 3 problems:")
    assert lines[1:] == [
        "  - entry 'toy_a', field 'control_hz': expected a number of Hz, found 'fast'",
        "  - entry 'toy_b', field 'joint_limits': expected 6 [lower, upper] pairs (one per joint), "
        "found 5",
        "  - entry 'toy_c', field 'workspace.x': min 0.8 is greater than max 0.2 (inverted range)",
    ]


def _entry() -> dict[str, Any]:
    data = json.loads(VALID.read_text())
    return dict(data["embodiments"]["toy6"])


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"urdf": "missing.urdf"}, r"entry 'toy6', field 'urdf': file not found: .*missing\.urdf"),
        ({"urdf": "package:nowhere/x.urdf"}, r"field 'urdf': urdf: unknown package 'nowhere'"),
        (
            {"joint_name": ["j1"]},
            r"field 'joint_name': unknown field \(did you mean 'joint_names'\?\)",
        ),
        (
            {"joint_names": "j1 j2"},
            r"field 'joint_names': expected a list of strings, found 'j1 j2'",
        ),
        (
            {"action_mask": "1111111"},
            r"field 'action_mask': expected a list of 7 true/false values",
        ),
        ({"dof": 7}, r"field 'dof': 7 does not match the 6 joint_names"),
        ({"control_hz": 0}, r"field 'control_hz': expected a positive number, found 0"),
        ({"gripper": {"type": "suction"}}, r"field 'gripper': gripper\.type: expected one of"),
        (
            {"T_ee_tcp": {"translation": [0, 0, 0], "quaternion_xyzw": [0, 0, 0, 2]}},
            r"field 'T_ee_tcp': quaternion_xyzw: expected unit norm",
        ),
        ({"base_link": 3}, r"field 'base_link': expected a non-empty string, found 3"),
    ],
)
def test_field_problems_name_entry_and_field(
    tmp_path: Path, change: dict[str, Any], match: str
) -> None:
    shutil.copy(BAD / "good_arm.urdf", tmp_path / "good_arm.urdf")
    entry = {**_entry(), **change}
    path = tmp_path / "reg.json"
    path.write_text(json.dumps({"schema": 1, "embodiments": {"toy6": entry}}))
    with pytest.raises(RegistryError, match=match):
        read_registry_file(path)


def test_file_level_problems(tmp_path: Path) -> None:
    path = tmp_path / "reg.json"
    for text, match in [
        ("", r"registry file is empty"),
        ("[1, 2]", r"expected a JSON object at the top level, found list"),
        ('{"schema": true, "embodiments": {}}', r"field 'schema': expected version 1, found True"),
        ('{"schema": 1}', r"field 'embodiments': expected an object of robots, found NoneType"),
        ("[" * 100000, r"not valid JSON"),
        ('{"schema": ' + "1" * 5000 + "}", r"not valid JSON"),
    ]:
        path.write_text(text)
        with pytest.raises(RegistryError, match=match):
            read_registry_file(path)
    path.write_bytes(b"\xff\xfe{}")
    with pytest.raises(RegistryError, match=r"registry is not UTF-8 text"):
        read_registry_file(path)
    with pytest.raises(RegistryError, match=r"registry file not found"):
        read_registry_file(tmp_path / "absent.json")


def test_round_trip_and_format(tmp_path: Path) -> None:
    configs = read_registry_file(VALID)
    text = registry_to_json(configs)
    assert format_registry_json(json.loads(text)) == text
    assert '"joint_names": ["j1", "j2", "j3", "j4", "j5", "j6"]' in text
    again = parse_registry_text(text, VALID)
    assert again == configs


def test_user_registry_beside_builtins(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    builtin = tmp_path / "builtin.json"
    shutil.copy(VALID, builtin)
    shutil.copy(BAD / "good_arm.urdf", tmp_path / "good_arm.urdf")
    monkeypatch.setattr(registry, "BUILTIN_REGISTRY", builtin)
    user = tmp_path / "user.json"
    entry = _entry()
    user.write_text(json.dumps({"schema": 1, "embodiments": {"toy_b": entry}}))
    reg = load_registry(user)
    assert reg.names == ("toy6", "toy_b") and reg.sources == (builtin, user)
    monkeypatch.setenv(registry.REGISTRY_ENV, str(user))
    assert load_registry().names == ("toy6", "toy_b")
    with pytest.raises(UnknownEmbodimentError, match=r"unknown embodiment 'toy_c' \(did you mean"):
        reg["toy_c"]
    user.write_text(json.dumps({"schema": 1, "embodiments": {"toy6": entry}}))
    with pytest.raises(
        RegistryError, match=r"user\.json: names already registered as built-ins: toy6"
    ):
        load_registry(user)


# --------------------------------------------------------------------------------- fuzzing
_json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**6), 10**6)
    | st.floats(allow_nan=True)
    | st.text(max_size=8),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)


@st.composite
def _mutated_registry(draw: st.DrawFn) -> str:
    body: Any = json.loads(VALID.read_text())
    entry = body["embodiments"]["toy6"]
    for _ in range(draw(st.integers(1, 4))):
        target = draw(st.sampled_from(["entry", "top", "gripper", "name"]))
        if target == "entry":
            key = draw(st.sampled_from([*sorted(entry), "extra"]))
            if draw(st.booleans()):
                entry[key] = draw(_json_values)
            else:
                entry.pop(key, None)
        elif target == "gripper" and isinstance(entry.get("gripper"), dict):
            key = draw(st.sampled_from(["type", "joint_names", "qpos_open", "width_range", "x"]))
            entry["gripper"][key] = draw(_json_values)
        elif target == "top":
            body[draw(st.sampled_from(["schema", "embodiments", "other"]))] = draw(_json_values)
        else:
            name = draw(st.sampled_from(["", "Toy", "bridge", "x" * 40, "ok_name", "1abc"]))
            body["embodiments"] = {name: entry} if isinstance(body.get("embodiments"), dict) else {}
    text = json.dumps(body)
    if draw(st.booleans()):
        pos = draw(st.integers(0, len(text)))
        text = (
            text[:pos]
            + draw(st.sampled_from(["", "}", ",", '"', "NaN", "1e999"]))
            + text[pos + 1 :]
        )
    return text


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(text=_mutated_registry())
def test_fuzz_read_registry_only_xembody_errors(tmp_path: Path, text: str) -> None:
    shutil.copy(BAD / "good_arm.urdf", tmp_path / "good_arm.urdf")
    path = tmp_path / "reg.json"
    path.write_text(text)
    try:
        configs = read_registry_file(path)
    except XEmbodyError as exc:
        assert str(exc).startswith(str(path))
    else:
        # whatever loads must serialize and load again identically
        assert parse_registry_text(registry_to_json(configs), path) == configs
