"""``xembody audit`` on small kinematic datasets: the decision rule, what stays undetermined, bad
input, the report, ``--json`` and ``--card``."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from xembody.cli import main
from xembody.interchange.audit import audit
from xembody.interchange.audit.findings import decide
from xembody.interchange.audit.sources import RawSource
from xembody.interchange.audit.sources.fields import resolve
from xembody.normalize.conventions import (
    ActionConventions,
    Conventions,
    GripperEncoding,
    StateConventions,
    to_foreign,
)

from .synthetic import joint_episodes
from .writers import write

EULER_STATE = StateConventions(
    size=7, rotation="euler_zyx_intrinsic", gripper=GripperEncoding(6, (0.0, 0.08))
)


def _dataset(
    path: Path,
    conventions: Conventions,
    *,
    layout: str = "recordings",
    joints: bool = True,
    single_axis: bool = False,
    n: int = 6,
) -> Path:
    keys = {"recordings": ("state", "actions", "joint_positions", "gripper_qpos", "timestamps"),
            "lerobot": ("observation.state", "action", "observation.joint_state",
                        "observation.gripper_qpos", "timestamp")}[layout]  # fmt: skip
    episodes = []
    for common, grip in joint_episodes(n, single_axis=single_axis):
        f = to_foreign(conventions, common)
        arrays = {keys[1]: f.action}
        if f.state is not None:
            arrays[keys[0]] = f.state
        if joints:
            assert common.joints is not None
            arrays[keys[2]], arrays[keys[3]] = common.joints, grip
        arrays[keys[4]] = common.timestamps if layout == "lerobot" else common.timestamps[:, None]  # type: ignore[index]
        episodes.append(arrays)
    return write(layout, path, episodes, fps=20.0)


def test_decide_margins() -> None:
    high = decide("x", {"a": 1e-7, "b": 1e-3})
    assert (high.value, high.confidence) == ("a", "high")
    medium = decide("x", {"a": 0.02, "b": 0.5})
    assert (medium.value, medium.confidence) == ("a", "medium")
    tie = decide("x", {"a": 0.01, "b": 0.05})
    assert tie.confidence == "undetermined" and "fit alike" in tie.value.reason
    assert tie.runner_up == "b" and tie.winner_residual == 0.01
    none = decide("x", {"a": 0.4, "b": 10.0})
    assert none.confidence == "undetermined" and "no candidate explains" in none.value.reason
    quiet = decide("x", {"a": float("nan")}, unexcited="it never moves")
    assert quiet.value.reason == "it never moves"


def test_recovers_a_foreign_dataset_with_forward_kinematics(tmp_path: Path) -> None:
    truth = Conventions(
        state=EULER_STATE,
        action=ActionConventions(
            lag=0, frame="tool", translation_unit="mm", rotation="euler_xzy_extrinsic",
            rotation_unit="deg", gripper=GripperEncoding(6, (-1.0, 1.0), "closed_high"),
        ),
    )  # fmt: skip
    result = audit(_dataset(tmp_path, truth), robot="panda")
    got = {f.field: f.value for f in result.findings if f.determined}
    assert got["action.kind"] == "ee_delta" and got["action.lag"] == 0
    assert got["action.frame"] == "tool" and got["action.rotation"] == "euler_xzy_extrinsic"
    assert got["state.rotation"] == "euler_zyx_intrinsic" and got["state.position_unit"] == "m"
    assert got["action.translation"][0] == "mm" and got["action.rotation_scale"][0] == "deg"
    assert got["action.gripper.index"] == 6 and got["action.gripper.polarity"] == "closed_high"
    assert got["action.gripper.range"] == (-1.0, 1.0)
    np.testing.assert_allclose(got["state.base"].matrix, np.eye(4), atol=1e-4)
    assert result.conventions.undetermined() == {}
    assert result.finding("action.rotation").runner_up is not None


def test_single_axis_rotation_leaves_the_euler_order_undetermined(tmp_path: Path) -> None:
    truth = Conventions(state=EULER_STATE,
                        action=ActionConventions(rotation="euler_zyx_intrinsic"))  # fmt: skip
    result = audit(_dataset(tmp_path, truth, single_axis=True), robot="panda")
    finding = result.finding("action.rotation")
    assert not finding.determined and "one axis" in finding.value.reason, finding
    assert not result.finding("state.tcp").determined  # turning about one axis leaves it open
    # the absolute orientation still tells the state's representation apart here
    state = result.finding("state.rotation")
    assert not state.determined or state.value == "euler_zyx_intrinsic"
    assert result.finding("action.kind").value == "ee_delta"
    assert result.finding("action.frame").value == "base"


def test_without_a_physical_gripper_reference_polarity_is_undetermined(tmp_path: Path) -> None:
    truth = Conventions(state=replace(EULER_STATE, gripper=GripperEncoding(None), size=6))
    result = audit(_dataset(tmp_path, truth, joints=False))
    for name in ("action.gripper.polarity", "action.gripper.mode", "state.base"):
        assert not result.finding(name).determined
    assert "no gripper state" in result.finding("action.gripper.polarity").value.reason
    assert result.finding("action.gripper.index").value == 6  # the one column left over
    assert result.finding("state.position_unit").confidence == "low"


def test_euler_axes_relabelled_cyclically_need_forward_kinematics(tmp_path: Path) -> None:
    truth = Conventions(state=replace(EULER_STATE, rotation="euler_xyz_extrinsic"))
    without = audit(_dataset(tmp_path / "a", truth, joints=False))
    for name in ("state.rotation", "action.rotation"):
        finding = without.finding(name)
        assert not finding.determined and "relabelled cyclically" in finding.value.reason
    with_fk = audit(_dataset(tmp_path / "b", truth), robot="panda")
    assert with_fk.finding("state.rotation").value == "euler_xyz_extrinsic"
    assert with_fk.finding("action.rotation").value == "euler_xyz_extrinsic"


def test_joint_velocity_needs_the_rate(tmp_path: Path) -> None:
    truth = Conventions(
        action=ActionConventions(kind="joint_velocity", size=8, gripper=GripperEncoding(7))
    )
    result = audit(_dataset(tmp_path, truth, layout="lerobot"), robot="panda")
    assert result.finding("action.kind").value == "joint_velocity"
    assert result.finding("control_hz").value == 20.0


def test_episodes_of_another_convention_are_named(tmp_path: Path) -> None:
    common, other = Conventions.common(), Conventions(action=ActionConventions(lag=2))
    episodes = []
    for i, (episode, _) in enumerate(joint_episodes(8)):
        f = to_foreign(other if i in (2, 5) else common, episode)
        episodes.append({"state": f.state, "actions": f.action})
    result = audit(write("recordings", tmp_path, episodes))  # type: ignore[arg-type]
    assert not result.finding("action.lag").determined  # a quarter of the data says otherwise
    found = result.finding("consistency")
    assert found.answer == "2 of 8 episodes differ", found
    assert [w.rsplit(", ", 1)[1] for w in found.value] == ["episode_2", "episode_5"]


def test_a_state_inside_a_wider_field_is_named_by_columns(tmp_path: Path) -> None:
    episodes = []
    for episode, _ in joint_episodes(6):
        f = to_foreign(Conventions.common(), episode)
        assert episode.joints is not None and f.state is not None
        packed = np.concatenate([episode.joints[:, :6], f.state], axis=1)  # Berkeley UR5 style
        episodes.append({"robot_state": packed, "actions": f.action})
    source = write("recordings", tmp_path, episodes)  # type: ignore[arg-type]
    result = audit(source, state_key="robot_state[6:14]")
    assert result.finding("state.rotation").value == "quat_xyzw"
    assert result.columns["state"][0] == "robot_state[6]"


def test_fractal_style_action_dict_is_read_by_name() -> None:
    fields = {
        "observation/base_pose_tool_reached": (7,),
        "observation/gripper_closed": (1,),
        "action/world_vector": (3,),
        "action/rotation_delta": (3,),
        "action/gripper_closedness_action": (1,),
        "action/terminate_episode": (3,),
        "action/base_displacement_vector": (2,),
    }
    source = RawSource(Path("fractal"), "rlds", fields, lambda: iter(()))
    keys = resolve(source)
    assert keys.keys["action"] == (
        "action/world_vector", "action/rotation_delta", "action/gripper_closedness_action",
    )  # fmt: skip
    assert keys.keys["state"] == (
        "observation/base_pose_tool_reached",
        "observation/gripper_closed",
    )
    assert set(keys.ignored) == {"action/terminate_episode", "action/base_displacement_vector"}


def test_report_json_and_card(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from xembody.normalize.card import load_card

    truth = Conventions(state=EULER_STATE)
    source = _dataset(tmp_path / "data", truth)
    code = main(["audit", str(source), "--robot", "panda", "--json", str(tmp_path / "a.json"),
                 "--card", str(tmp_path / "embodiment.json")])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0
    lines = out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("convention"))
    column = lines[header].index("confidence")
    rows = lines[header + 2 : lines.index("", header)]
    assert rows and all(r[column:].split()[0] in ("high", "medium", "low") for r in rows)
    assert any(line.startswith("state.rotation ") and "euler_zyx_intrinsic" in line
               and "vs" in line for line in lines)  # fmt: skip
    doc = json.loads((tmp_path / "a.json").read_text())
    assert {f["field"] for f in doc["findings"]} >= {"action.kind", "state.rotation"}
    card = load_card(tmp_path / "embodiment.json")
    assert card.conventions == Conventions.from_dict(doc["conventions"])
    assert card.keys.state == ("state",) and card.keys.joints == "joint_positions"
    assert card.robots[0].name == "panda"


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("no-state", r"field 'state': no end-effector state found"),
        ("single-step", r"field 'action': 1 step\(s\); the audit needs episodes of at least 2"),
        ("nan", r"field 'state': NaN or inf at step 3"),
        ("bad-key", r"--state-key 'eef': no field named 'eef' in .* \(fields: "),
    ],
)
def test_bad_input_is_one_error_line(
    case: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import re

    common, _ = joint_episodes(1)[0]
    f = to_foreign(Conventions.common(), common)
    arrays = {"state": f.state, "actions": f.action}
    argv = ["audit"]
    if case == "no-state":
        arrays.pop("state")
    elif case == "single-step":
        arrays = {k: v[:1] for k, v in arrays.items()}  # type: ignore[index]
    elif case == "nan":
        arrays["state"] = arrays["state"].copy()  # type: ignore[union-attr]
        arrays["state"][3, 4] = np.nan  # type: ignore[index]
    else:
        argv += ["--state-key", "eef"]
    source = write("recordings", tmp_path, [arrays])  # type: ignore[list-item]
    assert main([*argv, str(source)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and re.search(message, err[0]), err
