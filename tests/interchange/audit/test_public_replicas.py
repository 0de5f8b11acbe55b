"""Public datasets' conventions, replicated from our simulated recordings: ``audit`` names them.

Each replica is a small TFDS/RLDS dataset written from the audit corpus's robosuite episodes with
a public dataset's field names, layout, units and conventions. What the public source STATES is
what the audit must name (cited below: repository, path and lines, at the commits the docs name);
what the source leaves open the replica chooses, and nothing is claimed about it. Where the
source states a convention that the dataset's own fields cannot show (a gripper's polarity with
no gripper joint to tell open from closed), the audit must say "undetermined", never a wrong
answer. The same table, with the audit's answers, is in docs/audit.md ("Public datasets,
replicated").

Sources (read with the ``fetch`` tool; CI reads none of them):

- Octo 241fb35: ``octo/data/oxe/oxe_dataset_configs.py`` (``ProprioEncoding`` L18-26,
  ``ActionEncoding`` L29-38, entries L42-61, L62-75, L118-127), ``octo/data/oxe/
  oxe_standardization_transforms.py`` (bridge L27-39, RT-1 L42-65, TACO L104-126, Berkeley UR5
  L243-268), ``octo/data/utils/data_utils.py`` (``binarize_gripper_actions`` L296-301,
  ``rel2abs_gripper_actions`` L363-368);
- OpenVLA c8f03f4: ``prismatic/vla/datasets/rlds/oxe/transforms.py`` (``libero_dataset_transform``
  L827-842), ``experiments/robot/libero/regenerate_libero_dataset.py`` (state L164-171),
  ``experiments/robot/libero/libero_utils.py`` (the open action L28-30),
  ``prismatic/vla/datasets/rlds/oxe/utils/droid_utils.py`` (``droid_baseact_transform`` L66-95);
- DROID 1548722: ``the-droid-dataset.md`` in its docs (the RLDS schema L48-81),
  ``droid/misc/transformations.py`` (``quat_to_euler`` L6-7), ``droid/franka/robot.py``
  (``get_gripper_position`` L150-151, ``cartesian_position`` L158-162);
- CALVIN fa03f01 (TACO play's format): ``dataset/README.md`` (actions L69-84), ``README.md``
  (proprioceptive state L93).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from xembody.normalize.conventions import (
    ActionConventions,
    CommonEpisode,
    Conventions,
    GripperEncoding,
    Scaling,
    StateConventions,
    Undetermined,
    to_foreign,
)

from .sim_recordings import SimEpisode, clean_episode
from .writers import write_rlds

#: A check of the audit's conventions: ``(dotted field, expected value or a predicate, source)``.
Claim = tuple[str, Any, str]
#: ``(public field, vector, first column, last column + 1)``: where a public field's columns
#: come from (the replica's "state", "action" or "joints").
Column = tuple[str, str, int, int]


@dataclass(frozen=True)
class Replica:
    """One public dataset: the conventions the replica is written in, its fields, the claims."""

    name: str
    arm: str
    conventions: Conventions
    fields: tuple[Column, ...]
    claims: tuple[Claim, ...]
    #: stated by the source but not in the dataset's fields: the audit must say undetermined
    unknowable: tuple[Claim, ...] = ()
    audit_keys: Mapping[str, str] = field(default_factory=dict)
    #: the arm whose FK the joints are checked against (None: the dataset has no joints)
    robot: str | None = None
    #: unknowable fields whose undetermined reason must name the stated value among the
    #: candidates the data leaves (an Euler order up to a cyclic relabelling of the axes)
    narrowed: tuple[str, ...] = ()
    #: a known false answer of the audit on this replica (the test then fails strictly until
    #: it is fixed): the reason
    known_false: str | None = None


def _quaternion(value: Any) -> bool:
    return value in ("quat_xyzw", "quat_wxyz")


REPLICAS: tuple[Replica, ...] = (
    Replica(
        "bridge",
        "panda",
        Conventions(
            state=StateConventions(
                size=7, rotation="euler_xyz_extrinsic",
                gripper=GripperEncoding(6, (0.0, 1.0), "open_high"),
            ),
            action=ActionConventions(
                rotation="euler_xyz_extrinsic", gripper=GripperEncoding(6, (0.0, 1.0), "open_high")
            ),
        ),
        fields=(("observation/state", "state", 0, 7), ("action", "action", 0, 7)),
        claims=(
            ("action.kind", "ee_delta",
             "Octo oxe_dataset_configs.py L32 (EEF_POS: delta XYZ + roll-pitch-yaw), L60"),
            ("action.gripper.mode", "absolute",
             "Octo data_utils.py L296-301 (continuous: open near 1.0, closed near 0.0)"),
            ("action.gripper.range", (0.0, 1.0), "Octo data_utils.py L296-301"),
        ),
        unknowable=(
            ("state.rotation", "euler_xyz_extrinsic",
             "Octo oxe_dataset_configs.py L22 (POS_EULER: EEF XYZ + roll-pitch-yaw), L56-61"),
            ("action.rotation", "euler_xyz_extrinsic", "Octo oxe_dataset_configs.py L32"),
            ("action.gripper.polarity", "open_high", "Octo data_utils.py L299"),
        ),
        narrowed=("state.rotation", "action.rotation"),
    ),
    Replica(
        "fractal20220817_data",
        "kinova3",
        Conventions(
            state=StateConventions(gripper=GripperEncoding(7, (0.0, 1.0), "closed_high")),
            action=ActionConventions(
                rotation="rotvec", gripper=GripperEncoding(6, (0.0, 1.0), "closed_high", "delta")
            ),
        ),
        fields=(
            ("observation/base_pose_tool_reached", "state", 0, 7),
            ("observation/gripper_closed", "state", 7, 8),
            ("action/world_vector", "action", 0, 3),
            ("action/rotation_delta", "action", 3, 6),
            ("action/gripper_closedness_action", "action", 6, 7),
        ),
        claims=(
            ("state.rotation", _quaternion,
             "Octo oxe_dataset_configs.py L23 (POS_QUAT: EEF XYZ + quaternion), L42-47"),
            ("action.kind", "ee_delta", "Octo oxe_dataset_configs.py L46; transforms L47-54"),
            ("action.gripper.mode", "delta",
             "Octo data_utils.py L363-368 (relative: +1 closing, -1 opening); transforms L43-45"),
        ),
        unknowable=(("action.gripper.polarity", "closed_high", "Octo data_utils.py L365"),),
    ),
    Replica(
        "libero_spatial_no_noops",
        "panda",
        Conventions(
            state=StateConventions(
                size=8, rotation="rotvec", gripper=GripperEncoding(6, (0.0, 0.04), "open_high")
            ),
            action=ActionConventions(
                rotation="rotvec",
                translation_scaling=Scaling.fixed(0.05),
                rotation_scaling=Scaling.fixed(0.5),
                gripper=GripperEncoding(6, (-1.0, 1.0), "closed_high"),
            ),
        ),
        fields=(
            ("observation/state", "state", 0, 8),
            ("observation/joint_state", "joints", 0, 7),
            ("action", "action", 0, 7),
        ),
        claims=(
            ("state.rotation", "rotvec",
             "OpenVLA regenerate_libero_dataset.py L164-171 (eef_pos + quat2axisangle)"),
            ("action.kind", "ee_delta", "OpenVLA oxe/configs.py L645-650 (EEF_POS)"),
        ),
        unknowable=(
            ("action.gripper.range", (-1.0, 1.0),
             "OpenVLA oxe/transforms.py L828 (-1 (open)...1 (close)); libero_utils.py L28-30"),
            ("action.gripper.polarity", "closed_high", "OpenVLA oxe/transforms.py L828"),
        ),
        robot="panda",
    ),
    Replica(
        "droid",
        "panda",
        Conventions(
            state=StateConventions(
                size=7, rotation="euler_xyz_extrinsic",
                gripper=GripperEncoding(6, (0.0, 1.0), "closed_high"),
            ),
            action=ActionConventions(
                kind="ee_absolute", rotation="euler_xyz_extrinsic",
                gripper=GripperEncoding(6, (0.0, 1.0), "closed_high"),
            ),
        ),
        fields=(
            ("observation/cartesian_position", "state", 0, 6),
            ("observation/gripper_position", "state", 6, 7),
            ("observation/joint_position", "joints", 0, 7),
            ("action_dict/cartesian_position", "action", 0, 6),
            ("action_dict/gripper_position", "action", 6, 7),
        ),
        claims=(
            ("state.rotation", "euler_xyz_extrinsic",
             "DROID droid/franka/robot.py L158-162; droid/misc/transformations.py L6-7 "
             "(scipy 'xyz')"),
            ("state.rotation_unit", "rad", "DROID droid/misc/transformations.py L6 (degrees=False)"),
            ("action.kind", "ee_absolute",
             "DROID the-droid-dataset.md L72 (commanded Cartesian position)"),
            ("action.rotation", "euler_xyz_extrinsic", "DROID the-droid-dataset.md L63, L72"),
            ("action.gripper.range", (0.0, 1.0), "DROID droid/franka/robot.py L150-151"),
        ),
        unknowable=(
            ("action.gripper.polarity", "closed_high",
             "DROID droid/franka/robot.py L150-151 (1 - width / max width); OpenVLA "
             "droid_utils.py L77 (1 - gripper_position)"),
        ),
        audit_keys={
            "state_key": "observation/cartesian_position,observation/gripper_position",
            "action_key": "action_dict/cartesian_position,action_dict/gripper_position",
            "joints_key": "observation/joint_position",
        },
        robot="panda",
    ),
    Replica(
        "taco_play",
        "panda",
        Conventions(
            state=StateConventions(
                size=15, rotation="euler_xyz_extrinsic",
                gripper=GripperEncoding(6, (0.0, 0.08), "open_high"),
            ),
            action=ActionConventions(
                rotation="euler_xyz_extrinsic",
                translation_scaling=Scaling.fixed(0.02),
                rotation_scaling=Scaling.fixed(0.05),
                gripper=GripperEncoding(6, (-1.0, 1.0), "open_high"),
            ),
        ),
        fields=(("observation/robot_obs", "state", 0, 15), ("action/rel_actions_world", "action", 0, 7)),
        claims=(
            ("action.kind", "ee_delta", "CALVIN dataset/README.md L80-84 (rel_actions)"),
            ("action.frame", "base", "CALVIN dataset/README.md L82-83 (relative world coordinates)"),
            ("action.translation_scaling", lambda s: np.allclose(s.scale, 0.02),
             "CALVIN dataset/README.md L82 (scaling factor 50)"),
        ),
        unknowable=(
            ("state.rotation", "euler_xyz_extrinsic",
             "CALVIN README.md L93 (EE orientation in euler angles); Octo transforms L117-121"),
            ("action.rotation", "euler_xyz_extrinsic", "CALVIN dataset/README.md L83"),
            ("action.rotation_scaling", lambda s: np.allclose(s.scale, 0.05),
             "CALVIN dataset/README.md L83 (scaling factor 20)"),
            ("action.gripper.range", (-1.0, 1.0),
             "CALVIN dataset/README.md L84 (close = -1, open = 1); Octo transforms L107-112"),
            ("action.gripper.polarity", "open_high", "CALVIN dataset/README.md L84"),
        ),
        narrowed=("state.rotation", "action.rotation"),
        audit_keys={"state_key": "observation/robot_obs", "action_key": "action/rel_actions_world"},
    ),
    Replica(
        "berkeley_autolab_ur5",
        "ur5e",
        Conventions(
            state=StateConventions(
                size=15, position_index=6, rotation_index=9,
                gripper=GripperEncoding(13, (0.0, 1.0), "closed_high"),
            ),
            action=ActionConventions(
                gripper=GripperEncoding(6, (0.0, 1.0), "closed_high", "delta")
            ),
        ),
        fields=(
            ("observation/robot_state", "state", 0, 15),
            ("action/world_vector", "action", 0, 3),
            ("action/rotation_delta", "action", 3, 6),
            ("action/gripper_closedness_action", "action", 6, 7),
        ),
        claims=(
            ("state.position_index", 6, "Octo transforms L262-264 (robot_state[:, 6:14])"),
            ("state.rotation", _quaternion, "Octo oxe_dataset_configs.py L118-127 (POS_QUAT)"),
            ("state.rotation_index", 9, "Octo transforms L262-264 (xyz, then the quaternion)"),
            ("action.kind", "ee_delta", "Octo oxe_dataset_configs.py L126 (EEF_POS)"),
            ("action.gripper.mode", "delta",
             "Octo transforms L250-252 (rel2abs_gripper_actions); data_utils.py L363-368"),
        ),
        unknowable=(("action.gripper.polarity", "closed_high", "Octo data_utils.py L365"),),
    ),
)  # fmt: skip


def _vectors(replica: Replica, common: CommonEpisode) -> dict[str, np.ndarray]:
    foreign = to_foreign(replica.conventions, common)
    assert foreign.state is not None and common.joints is not None
    state = foreign.state.copy()
    if replica.name == "libero_spatial_no_noops":
        state[:, 7] = -state[:, 6]  # the second finger, mirrored (robot0_gripper_qpos)
    if replica.name == "taco_play":
        state[:, 7:14] = common.joints  # robot_obs: joint positions (7), gripper action (1)
        state[:, 14] = np.where(np.asarray(common.gripper_open) >= 0.5, 1.0, -1.0)
    if replica.name == "berkeley_autolab_ur5":
        state[:, :6] = common.joints  # robot_state: joints (6), EEF pose, gripper, blocked
    return {"state": state, "action": foreign.action, "joints": np.asarray(common.joints)}


def _episode(replica: Replica, common: CommonEpisode) -> dict[str, np.ndarray]:
    vectors = _vectors(replica, common)
    out: dict[str, list[np.ndarray]] = {}
    for key, vector, start, stop in replica.fields:
        out.setdefault(key, []).append(vectors[vector][:, start:stop])
    if replica.name == "fractal20220817_data":
        out["action/terminate_episode"] = [np.zeros((len(vectors["action"]), 3))]
    return {k: np.concatenate(v, axis=1) for k, v in out.items()}


def _check(conventions: Conventions, name: str, want: Any) -> bool:
    value: Any = conventions
    for part in name.split("."):
        value = getattr(value, part)
    if isinstance(value, Undetermined):
        return False
    if callable(want):
        return bool(want(value))
    if isinstance(want, tuple):
        return bool(np.allclose(np.asarray(value, float), np.asarray(want, float), atol=1e-6))
    return bool(value == want)


def _value(conventions: Conventions, name: str) -> Any:
    value: Any = conventions
    for part in name.split("."):
        value = getattr(value, part)
    return value


@pytest.fixture(scope="module")
def audited(
    audit_sim: Mapping[str, Sequence[SimEpisode]], tmp_path_factory: pytest.TempPathFactory
) -> dict[str, Any]:
    from xembody.interchange.audit import audit
    from xembody.robots.registry import load_registry

    registry = load_registry()
    root = tmp_path_factory.mktemp("replicas")
    out = {}
    for replica in REPLICAS:
        config = registry[replica.arm]
        episodes = [_episode(replica, clean_episode(config, e)) for e in audit_sim[replica.arm]]
        path = write_rlds(root / replica.name, episodes, name=replica.name)
        out[replica.name] = audit(path, robot=replica.robot, **replica.audit_keys)
    return out


def _case(replica: Replica) -> Any:
    if replica.known_false is None:
        return replica
    return pytest.param(replica, marks=pytest.mark.xfail(strict=True, reason=replica.known_false))


@pytest.mark.parametrize("replica", [_case(r) for r in REPLICAS], ids=[r.name for r in REPLICAS])
def test_audit_names_what_the_public_source_states(
    audited: Mapping[str, Any], replica: Replica
) -> None:
    conventions = audited[replica.name].conventions
    wrong = [
        f"{name}: audit says {_value(conventions, name)!r}, the source states {want!r} ({source})"
        for name, want, source in replica.claims
        if not _check(conventions, name, want)
    ]
    assert wrong == [], "\n".join(wrong)
    for name, want, source in replica.unknowable:
        value = _value(conventions, name)
        # the dataset's fields cannot show it: undetermined, or (if found anyway) the truth
        assert isinstance(value, Undetermined) or _check(conventions, name, want), (
            f"{name}: audit says {value!r}, the source states {want!r} ({source})"
        )
        if name in replica.narrowed and isinstance(value, Undetermined):
            assert str(want) in value.reason, f"{name}: {value.reason!r} leaves out {want!r}"


def test_replica_table(audited: Mapping[str, Any]) -> None:
    """The table of docs/audit.md ("Public datasets, replicated"), written to
    ``$XEMBODY_REPLICAS_JSON`` when set (a results record's output)."""
    rows = replica_table(audited)
    assert len({r[0] for r in rows}) == len(REPLICAS) >= 6
    target = os.environ.get("XEMBODY_REPLICAS_JSON")
    if target:
        columns = ["dataset", "convention", "the source states", "audit says", "source"]
        Path(target).write_text(json.dumps({"columns": columns, "rows": rows}, indent=1) + "\n")


def replica_table(audited: Mapping[str, Any]) -> list[list[str]]:
    """Rows ``[dataset, convention, source states, audit says, source]`` for docs/audit.md."""
    rows = []
    for replica in REPLICAS:
        conventions = audited[replica.name].conventions
        for name, want, source in (*replica.claims, *replica.unknowable):
            value = _value(conventions, name)
            said = f"undetermined ({value.reason})" if isinstance(value, Undetermined) else value
            stated = "a quaternion" if want is _quaternion else want
            if callable(stated):
                stated = {"action.translation_scaling": "0.02 m = 1.0 (x50)",
                          "action.rotation_scaling": "0.05 rad = 1.0 (x20)"}.get(name, name)  # fmt: skip
            rows.append([replica.name, name, str(stated), str(said), source])
    return rows
