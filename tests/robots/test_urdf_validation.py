"""URDF validation: real example-robot-data arms, a corpus of broken files, fuzzing."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_register import BAD, ERD, GOOD

from xembody.errors import URDFError, XEmbodyError
from xembody.robots.transforms import Transform
from xembody.robots.urdf_validation import (
    CONTINUOUS_LIMITS,
    UrdfReport,
    resolve_mesh_uri,
    validate_urdf,
)


def _variant(tmp_path: Path, old: str, new: str, name: str = "variant.urdf") -> Path:
    text = GOOD.read_text()
    assert old in text, old
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    ("rel", "ee", "dof", "mask", "base"),
    [
        ("ur_description/urdf/ur3_robot.urdf", "tool0", 6, (True,) * 7, "world"),
        (
            "so_arm_description/urdf/so101.urdf",
            "gripper_frame_link",
            5,
            (True, True, True, False, True, True, True),
            "base_link",
        ),
        ("z1_description/urdf/z1.urdf", "gripperStator", 6, (True,) * 7, "world"),
    ],
)
def test_example_robot_data_arms(
    rel: str, ee: str, dof: int, mask: tuple[bool, ...], base: str
) -> None:
    report = validate_urdf(ERD / rel, ee_link=ee)
    assert isinstance(report, UrdfReport)
    assert report.dof == dof
    assert report.base_link == base
    assert report.chain_links[0] == base and report.chain_links[-1] == ee
    assert report.action_mask == mask
    assert report.jacobian_rank == min(dof, 6)
    assert 0.3 < report.reach < 1.0
    assert all(lo < hi for lo, hi in report.joint_limits)
    # every mesh of these packages resolves through package://example-robot-data/...
    assert not any("mesh" in w for w in report.warnings)
    if dof < 6:
        assert any("5-DoF arm" in w and "droll" in w for w in report.warnings)


def test_good_arm_report_and_summary() -> None:
    report = validate_urdf(GOOD, ee_link="tool")
    assert report.joint_names == ("j1", "j2", "j3", "j4", "j5", "j6")
    assert report.joint_limits == ((-2.5, 2.5),) * 6
    assert report.chain_links == ("base", "l1", "l2", "l3", "l4", "l5", "l6", "tool")
    assert report.warnings == ()
    assert report.joint("finger_joint").upper == 0.04
    text = "\n".join(report.summary_lines())
    assert "DoF         6" in text and "j6" in text and "reach" in text
    # link lengths along the chain bound the reach: 0.1+0.1+0.3+0.25+0.05+0.05+0.05 = 0.9 m
    assert 0.8 < report.reach <= 0.9 + 1e-9
    lifted = validate_urdf(GOOD, ee_link="tool", T_canonical_urdfbase=Transform((0, 0, 2.0)))
    assert lifted.reach > 2.0
    with pytest.raises(
        URDFError, match=r"no joint named 'fingerjoint' \(did you mean 'finger_joint'"
    ):
        report.joint("fingerjoint")


def test_base_link_explicit_shortens_chain() -> None:
    report = validate_urdf(GOOD, base_link="l3", ee_link="tool")
    assert report.joint_names == ("j4", "j5", "j6")
    assert report.jacobian_rank == 3
    # three joints: translation kept, every rotation masked
    assert report.action_mask == (True, True, True, False, False, False, True)


@pytest.mark.parametrize(
    ("name", "match"),
    [
        ("malformed.urdf", r"malformed\.urdf:65: malformed XML: Opening and ending tag mismatch"),
        ("empty.urdf", r"empty\.urdf: file is empty"),
        (
            "duplicate_joint.urdf",
            r"duplicate_joint\.urdf:33: duplicate joint name 'j2' \(first defined on line 19\)",
        ),
        ("nan_limits.urdf", r"nan_limits\.urdf:26: joint 'j3' .*lower is missing or NaN"),
        (
            "inverted_limits.urdf",
            r"inverted_limits\.urdf:33: joint 'j4' .*inverted limits, lower 1\.5 > upper -1\.5",
        ),
        ("missing_limits.urdf", r"missing_limits\.urdf:19: joint 'j2' .*missing <limit"),
        ("zero_dof.urdf", r"zero_dof\.urdf: zero DoF"),
    ],
)
def test_corpus_errors(name: str, match: str) -> None:
    with pytest.raises(URDFError, match=match):
        validate_urdf(BAD / name, ee_link="tool")


def test_unknown_links_suggest_closest() -> None:
    with pytest.raises(
        URDFError, match=r"ee_link 'tool0' is not a link .*\(did you mean 'tool'\?\)"
    ):
        validate_urdf(GOOD, ee_link="tool0")
    with pytest.raises(URDFError, match=r"base_link 'bse' is not a link .*did you mean 'base'"):
        validate_urdf(GOOD, base_link="bse", ee_link="tool")


def test_links_not_connected() -> None:
    path = BAD / "not_connected.urdf"
    assert validate_urdf(path, ee_link="tool").dof == 6  # the island does not disturb the arm
    with pytest.raises(
        URDFError,
        match=r"no serial chain from base_link 'base' to ee_link 'island_ee': the links are not "
        r"connected; ee_link 'island_ee' hangs below root link 'island_root'",
    ):
        validate_urdf(path, base_link="base", ee_link="island_ee")
    with pytest.raises(URDFError, match=r"ee_link 'base' is above base_link 'tool' .*swapped"):
        validate_urdf(path, base_link="tool", ee_link="base")


def test_missing_mesh_is_only_a_warning() -> None:
    report = validate_urdf(BAD / "missing_mesh.urdf", ee_link="tool")
    assert report.dof == 6
    assert report.warnings == (
        "1 mesh file(s) not found (kinematics need no meshes): "
        "package://toy_description/meshes/base.stl (line 4)",
    )


def test_resolve_mesh_uri(tmp_path: Path) -> None:
    pkg = tmp_path / "share" / "toy_description"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "urdf").mkdir()
    (pkg / "meshes" / "a.stl").write_bytes(b"solid")
    urdf_dir = pkg / "urdf"
    assert (
        resolve_mesh_uri("package://toy_description/meshes/a.stl", urdf_dir) == pkg / "meshes/a.stl"
    )
    assert resolve_mesh_uri("../meshes/a.stl", urdf_dir) == urdf_dir / "../meshes/a.stl"
    assert resolve_mesh_uri(f"file://{pkg}/meshes/a.stl", urdf_dir) == pkg / "meshes/a.stl"
    assert resolve_mesh_uri("package://toy_description/meshes/b.stl", urdf_dir) is None
    assert resolve_mesh_uri("http://example.com/a.stl", urdf_dir) is None


def test_continuous_joint_gets_wide_limits_and_a_warning(tmp_path: Path) -> None:
    old = (
        '<joint name="j6" type="revolute">\n    <parent link="l5"/>\n    <child link="l6"/>\n'
        '    <origin xyz="0.05 0 0" rpy="0 0 0"/>\n    <axis xyz="1 0 0"/>\n'
        '    <limit lower="-2.5" upper="2.5" effort="10" velocity="2"/>'
    )
    new = old.replace('type="revolute"', 'type="continuous"').replace(
        '<limit lower="-2.5" upper="2.5" effort="10" velocity="2"/>', ""
    )
    report = validate_urdf(_variant(tmp_path, old, new), ee_link="tool")
    assert report.joint_limits[-1] == CONTINUOUS_LIMITS == (-2 * math.pi, 2 * math.pi)
    assert report.joint_types[-1] == "continuous"
    assert any("joint 'j6' is continuous: given limits [-2pi, 2pi]" in w for w in report.warnings)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        (
            '<joint name="j2" type="revolute">',
            '<joint name="j2" type="revolut">',
            r":19: joint 'j2': type 'revolut' is not one of .*did you mean 'revolute'",
        ),
        (
            '<joint name="j2" type="revolute">',
            '<joint name="j2" type="floating">',
            r":19: joint 'j2' \(floating, in the arm chain\): floating joints cannot",
        ),
        (
            '<axis xyz="0 1 0"/>',
            '<axis xyz="0 0 0"/>',
            r":23: joint 'j2' <axis>: xyz has zero length",
        ),
        (
            '<origin xyz="0 0 0.3" rpy="0 0 0"/>',
            '<origin xyz="0 0 abc" rpy="0 0 0"/>',
            r":29: joint 'j3' <origin>: xyz='0 0 abc' is not 3 numbers",
        ),
        (
            '<origin xyz="0 0 0.3" rpy="0 0 0"/>',
            '<origin xyz="0 0" rpy="0 0 0"/>',
            r":29: joint 'j3' <origin>: xyz='0 0' has 2 numbers, expected 3",
        ),
        (
            '<origin xyz="0 0 0.3" rpy="0 0 0"/>',
            '<origin xyz="0 0 inf" rpy="0 0 0"/>',
            r":29: joint 'j3' <origin>: xyz='0 0 inf' must be finite numbers",
        ),
        (
            '<child link="l3"/>',
            '<child link="l33"/>',
            r":28: joint 'j3': child link 'l33' is not defined \(did you mean 'l3'\?\)",
        ),
        (
            '<child link="l3"/>',
            '<child link="l2"/>',
            r":26: joint 'j3': link 'l2' already has parent joint 'j2' \(line 19\); a URDF must be a tree",
        ),
        (
            '<link name="l4"/>',
            '<link name="l3"/>',
            r":7: duplicate link name 'l3' \(first defined on line 6\)",
        ),
        ('<link name="l4"/>', "<link/>", r":7: <link> without a 'name' attribute"),
        (
            '<joint name="j2" type="revolute">',
            '<joint name="j2" type="revolute"><mimic joint="j1"/>',
            r":19: joint 'j2' .*mimics joint 'j1'; mimic joints in the arm chain",
        ),
        (
            'lower="-2.5" upper="2.5" effort="10" velocity="2"/>\n  </joint>\n  <joint name="j3"',
            'lower="0.5" upper="0.5"/>\n  </joint>\n  <joint name="j3"',
            r":19: joint 'j2' .*lower == upper == 0\.5, the joint cannot move",
        ),
        (
            'lower="-2.5" upper="2.5" effort="10" velocity="2"/>\n  </joint>\n  <joint name="j3"',
            'lower="-inf" upper="2.5"/>\n  </joint>\n  <joint name="j3"',
            r":19: joint 'j2' .*lower=-inf is not finite",
        ),
        (
            'lower="-2.5" upper="2.5" effort="10" velocity="2"/>\n  </joint>\n  <joint name="j3"',
            'lower="-2.5" upper="two"/>\n  </joint>\n  <joint name="j3"',
            r":24: joint 'j2' <limit>: upper='two' is not a number",
        ),
        ('<robot name="toy6">', '<robt name="toy6">', r":65: malformed XML"),
    ],
)
def test_structural_errors(tmp_path: Path, old: str, new: str, match: str) -> None:
    with pytest.raises(URDFError, match=r"variant\.urdf" + match):
        validate_urdf(_variant(tmp_path, old, new), ee_link="tool")


def test_file_level_errors(tmp_path: Path) -> None:
    with pytest.raises(URDFError, match=r"nope\.urdf: URDF file not found"):
        validate_urdf(tmp_path / "nope.urdf", ee_link="tool")
    with pytest.raises(URDFError, match=r"is a directory, expected a URDF file"):
        validate_urdf(tmp_path, ee_link="tool")
    (tmp_path / "sdf.urdf").write_text('<?xml version="1.0"?>\n<sdf version="1.6"/>\n')
    with pytest.raises(URDFError, match=r"sdf\.urdf:2: root element is <sdf>, expected <robot>"):
        validate_urdf(tmp_path / "sdf.urdf", ee_link="tool")
    (tmp_path / "bin.urdf").write_bytes(bytes(range(256)))
    with pytest.raises(URDFError, match=r"bin\.urdf(:\d+)?: malformed XML"):
        validate_urdf(tmp_path / "bin.urdf", ee_link="tool")
    (tmp_path / "nolinks.urdf").write_text('<robot name="x"/>')
    with pytest.raises(URDFError, match=r"nolinks\.urdf:1: the <robot> has no <link> elements"):
        validate_urdf(tmp_path / "nolinks.urdf", ee_link="tool")


def test_numpy_fk_is_deterministic_and_bounded() -> None:
    a = validate_urdf(GOOD, ee_link="tool", T_ee_tcp=Transform((0, 0, 0.1)))
    b = validate_urdf(GOOD, ee_link="tool", T_ee_tcp=Transform((0, 0, 0.1)))
    assert a == b
    assert a.reach <= 1.0 + 1e-9  # 0.9 m of links + the 0.1 m TCP offset
    assert np.isfinite(a.reach)


def test_an_axis_of_finite_numbers_whose_length_overflows_is_a_direction(tmp_path: Path) -> None:
    """``xyz="1e308 1e308 1e308"``: finite numbers, a length past float64; the axis is their
    direction, as ``1 1 1`` would give."""
    big = validate_urdf(
        _variant(tmp_path, '<axis xyz="1 0 0"/>', '<axis xyz="1e308 1e308 1e308"/>', "big.urdf"),
        ee_link="tool",
    )
    unit = validate_urdf(
        _variant(tmp_path, '<axis xyz="1 0 0"/>', '<axis xyz="1 1 1"/>', "unit.urdf"),
        ee_link="tool",
    )
    assert np.isfinite(big.reach) and big.reach == pytest.approx(unit.reach, abs=1e-12)


def test_one_model_serves_validation_and_kinematics(tmp_path: Path) -> None:
    """validate_urdf and Kinematics read the same chain: reach = max |FK| over the same samples."""
    from xembody.robots.config import RobotConfig
    from xembody.robots.kinematics import Kinematics
    from xembody.robots.urdf_validation import REACH_SAMPLES

    tcp = Transform((0.0, 0.0, 0.1))
    report = validate_urdf(GOOD, ee_link="tool", T_ee_tcp=tcp, seed=3)
    cfg = RobotConfig(
        name="toy6", urdf=str(GOOD), base_link=report.base_link, ee_link="tool",
        joint_names=report.joint_names, joint_limits=report.joint_limits, T_ee_tcp=tcp,
    )  # fmt: skip
    kin = Kinematics(cfg)
    q = np.random.default_rng(3).uniform(kin.lower, kin.upper, size=(REACH_SAMPLES, kin.dof))
    assert np.linalg.norm(kin.fk(q)[:, :3, 3], axis=1).max() == report.reach
    assert kin.chain.links == report.chain_links


def test_model_is_reparsed_when_the_file_changes(tmp_path: Path) -> None:
    from xembody.robots.urdf_model import load_urdf

    path = _variant(
        tmp_path, '<origin xyz="0 0 0.3" rpy="0 0 0"/>', '<origin xyz="0 0 0.3" rpy="0 0 0"/>'
    )
    first = load_urdf(path)
    assert load_urdf(path) is first  # cached by path and content
    path.write_text(GOOD.read_text().replace('<origin xyz="0 0 0.3"', '<origin xyz="0 0 0.4"', 1))
    second = load_urdf(path)
    assert second is not first
    j3 = next(j for j in second.chain(None, "tool").joints if j.name == "j3")
    np.testing.assert_array_equal(j3.origin[:3, 3], [0.0, 0.0, 0.4])
    assert j3.origin.dtype == np.float64 and j3.info.line == 26


# --------------------------------------------------------------------------------- fuzzing
_GOOD_BYTES = GOOD.read_bytes()


@st.composite
def _mutated_urdf(draw: st.DrawFn) -> bytes:
    data = bytearray(_GOOD_BYTES)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["flip", "delete", "insert", "number"]))
        pos = draw(st.integers(0, len(data) - 1))
        if kind == "flip":
            data[pos] = draw(st.integers(0, 255))
        elif kind == "delete":
            del data[pos : pos + draw(st.integers(1, 40))]
        elif kind == "insert":
            data[pos:pos] = draw(
                st.sampled_from([b"<", b">", b'"', b"nan", b"-1e999", b"<joint/>", b"\x00", b"&x;"])
            )
        else:
            text = data.decode("latin-1")
            for token in ("-2.5", "2.5", "0.04", "0 1 0", "1 0 0"):
                if token in text and draw(st.booleans()):
                    repl = draw(st.sampled_from(["nan", "inf", "", "1 2", "3", "x", "-9"]))
                    text = text.replace(token, repl, 1)
            data = bytearray(text.encode("latin-1"))
        if not data:
            break
    return bytes(data)


_VALUES = [
    "",
    "nan",
    "inf",
    "-1e999",
    "0",
    "0 0 0",
    "1 2",
    "a b c",
    "l3",
    "tool",
    "base",
    "j1",
    "fixed",
    "continuous",
    "prismatic",
    "planar",
    "-3 3",
    "1e308 1e308 1e308",
]


@st.composite
def _mutated_tree(draw: st.DrawFn) -> bytes:
    """Well-formed XML with wrong attribute values, dropped or duplicated elements."""
    from lxml import etree

    root = etree.fromstring(_GOOD_BYTES)
    for _ in range(draw(st.integers(1, 5))):
        elements = [el for el in root.iter() if isinstance(el.tag, str)]
        el = elements[draw(st.integers(0, len(elements) - 1))]
        kind = draw(st.sampled_from(["attr", "drop", "dup", "drop_attr"]))
        if kind == "attr" and el.attrib:
            key = draw(st.sampled_from(sorted(el.attrib)))
            el.set(key, draw(st.sampled_from(_VALUES)))
        elif kind == "drop_attr" and el.attrib:
            del el.attrib[draw(st.sampled_from(sorted(el.attrib)))]
        elif kind == "drop" and el.getparent() is not None:
            el.getparent().remove(el)
        elif kind == "dup" and el.getparent() is not None:
            el.getparent().append(etree.fromstring(etree.tostring(el)))
    return etree.tostring(root)


@settings(
    max_examples=250, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    blob=st.one_of(_mutated_urdf(), _mutated_tree()),
    ee=st.sampled_from(["tool", "l6", "finger", "tol"]),
)
def test_fuzz_only_xembody_errors_escape(tmp_path: Path, blob: bytes, ee: str) -> None:
    path = tmp_path / "fuzz.urdf"
    path.write_bytes(blob)
    try:
        report = validate_urdf(path, ee_link=ee)
    except XEmbodyError as exc:
        assert str(exc).startswith(str(path))
    else:
        assert report.dof >= 1 and np.isfinite(report.reach)
