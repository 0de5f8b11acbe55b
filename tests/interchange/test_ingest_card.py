"""``ingest --card``: a card's conventions applied to foreign arrays give back the common steps.

The foreign arrays are written from IK pick episodes of two arms (tests/validate's recordings)
by the convention vocabulary's own :func:`to_foreign`, in conventions that differ from the common
ones in every item the card can state; :func:`card_to_native` with a card of those conventions
must reproduce the common state and action that the builder computes from the joints (1e-6), with
and without the joints, and refuse what it cannot convert, naming the card field.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "validate"))
from validate_recordings import task_episodes

from xembody.collect.checks import check_episode
from xembody.interchange.ingest.card import (
    CardConventionError,
    CardRecord,
    card_to_native,
)
from xembody.normalize import conventions as cv
from xembody.normalize.card import CardKeys, EmbodimentCard, with_robot, xdemo_card
from xembody.normalize.state import gripper_widths, tcp_poses
from xembody.normalize.steps import steps_from_joints
from xembody.robots.registry import load_registry
from xembody.robots.transforms import Transform

KEYS = CardKeys(state=("obs/pose", "obs/grip"), action=("act",), object_state="obs/objects")

#: Every item a card states, away from the common convention at once.
FOREIGN = cv.Conventions(
    state=cv.StateConventions(
        size=8,
        position_index=1,
        position_unit="mm",
        rotation_index=4,
        rotation="quat_wxyz",
        quat_sign="w_nonneg",
        gripper=cv.GripperEncoding(0, (-1.0, 1.0), "closed_high"),
        base=Transform((0.1, -0.2, 0.05), (0.0, 0.0, 0.38268343236, 0.92387953251)),
        tcp=Transform((0.0, 0.0, 0.02), (0.0, 0.0, 0.70710678118, 0.70710678118)),
    ),
    action=cv.ActionConventions(
        size=7,
        frame="tool",
        translation_index=1,
        translation_unit="cm",
        translation_scaling=cv.Scaling.fixed(2.0),
        rotation_index=4,
        rotation="euler_zyx_intrinsic",
        rotation_unit="deg",
        gripper=cv.GripperEncoding(0, (-1.0, 1.0), "closed_high"),
    ),
    control_hz=20.0,
)


def _split(state: np.ndarray) -> dict[str, np.ndarray]:
    return {"obs/pose": state[:, :7], "obs/grip": state[:, 7:]}


@pytest.fixture(scope="module")
def arms() -> dict[str, tuple]:
    registry = load_registry()
    out = {}
    for name in ("panda", "ur5e"):
        config = registry[name]
        out[name] = (config, task_episodes(config, session=0, episodes=2, steps=30))
    return out


def _common(config, episode, every: int = 1) -> tuple[cv.CommonEpisode, np.ndarray]:
    keep = np.arange(0, episode.num_steps, every)
    poses = tcp_poses(config, episode.joint_positions)[keep]
    width = gripper_widths(config, episode.gripper_qpos, (episode.num_steps,))[keep]
    opening = episode.common_action[keep, 6]
    return cv.CommonEpisode(poses, width, opening, None, episode.timestamps[keep]), keep


def _record(conventions: cv.Conventions, config, episode, *, joints: bool, every: int = 1):
    common, keep = _common(config, episode, every)
    foreign = cv.to_foreign(conventions, common)
    arrays = {
        "act": foreign.action,
        "obs/objects": episode.object_state[keep],
        **_split(foreign.state),
    }
    if joints:
        arrays["obs/q"] = episode.joint_positions[keep]
        arrays["obs/gq"] = episode.gripper_qpos[keep]
    return CardRecord(where=f"mem, episode_{episode.meta.episode_id}", arrays=arrays)


def _card(config, conventions: cv.Conventions, *, joints: bool) -> EmbodimentCard:
    keys = dataclasses.replace(
        KEYS, joints="obs/q" if joints else None, gripper_joints="obs/gq" if joints else None
    )
    return with_robot(EmbodimentCard("foreign", conventions, keys), config)


def _clean(config, episode):
    steps = steps_from_joints(
        config, episode.joint_positions, episode.gripper_qpos, episode.common_action[:, 6]
    )
    return steps.state.astype(np.float64), steps.raw / np.array([0.05] * 3 + [0.5] * 3 + [1.0])


@pytest.mark.parametrize("joints", [False, True], ids=["end-effector-only", "joints"])
@pytest.mark.parametrize("arm", ["panda", "ur5e"])
def test_card_reproduces_the_common_steps(arms, arm: str, joints: bool) -> None:
    config, episodes = arms[arm]
    card = _card(config, FOREIGN, joints=joints)
    for episode in episodes:
        native = card_to_native(
            card, "foreign.json", config, _record(FOREIGN, config, episode, joints=joints),
            task="pick", session=0, episode_id=episode.meta.episode_id,
        )  # fmt: skip
        assert check_episode(config, native) == []
        state, action = _clean(config, episode)
        if joints:
            assert native.has_joints
            np.testing.assert_allclose(native.joint_positions, episode.joint_positions, atol=1e-9)
            built, _ = _clean(config, native)
            np.testing.assert_allclose(built, state, atol=1e-6)
        else:
            assert not native.has_joints and native.state is not None
            np.testing.assert_allclose(native.state, state, atol=1e-6)
            np.testing.assert_allclose(native.common_action[:-1], action[:-1], atol=1e-6)
        np.testing.assert_allclose(
            native.common_action[:, 6], episode.common_action[:, 6], atol=1e-9
        )
        np.testing.assert_array_equal(native.object_state, episode.object_state)


def test_other_rate_is_resampled_and_the_motion_is_the_poses(arms) -> None:
    """10 Hz foreign data: resampled to the robot's 20 Hz; the motion is the resampled poses'."""
    config, episodes = arms["panda"]
    slow = dataclasses.replace(FOREIGN, control_hz=10.0)
    card = _card(config, slow, joints=False)
    episode = episodes[0]
    native = card_to_native(
        card, "foreign.json", config, _record(slow, config, episode, joints=False, every=2),
        task="pick", session=0, episode_id=0,
    )  # fmt: skip
    state, _ = _clean(config, episode)
    assert native.num_steps == len(np.arange(0, episode.num_steps, 2)) * 2 - 1
    np.testing.assert_allclose(native.timestamps, np.arange(native.num_steps) / 20.0)
    # every other step is a foreign sample: the pose is exact there
    assert native.state is not None
    np.testing.assert_allclose(native.state[::2, :7], state[::2, :7], atol=1e-6)
    from xembody.normalize.actions import actions_from_poses
    from xembody.robots.transforms import quat_xyzw_to_matrix

    T = np.tile(np.eye(4), (native.num_steps, 1, 1))
    T[:, :3, :3], T[:, :3, 3] = quat_xyzw_to_matrix(native.state[:, 3:7]), native.state[:, :3]
    motion = actions_from_poses(T, native.common_action[:, 6])[:, :6]
    np.testing.assert_allclose(
        native.common_action[:-1, :6], motion / np.array([0.05] * 3 + [0.5] * 3), atol=1e-9
    )


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"action": {"rotation": cv.Undetermined("rotations about one axis only")}}, "action.rotation"),
        ({"action": {"frame": cv.Undetermined("no rotation")}}, "action.frame"),
        ({"state": {"position_unit": cv.Undetermined("?")}}, "state.position_unit"),
        ({"action": {"gripper": cv.GripperEncoding(0, (-1.0, 1.0), cv.Undetermined("never closes"))}},
         "action.gripper.polarity"),
        ({"action": {"lag": cv.Undetermined("no motion")}}, "action.lag"),
    ],
)  # fmt: skip
def test_undetermined_field_is_refused_by_name(arms, change: dict, field: str) -> None:
    config, episodes = arms["panda"]
    conventions = FOREIGN
    for block, values in change.items():
        conventions = dataclasses.replace(
            conventions, **{block: dataclasses.replace(getattr(conventions, block), **values)}
        )
    record = _record(FOREIGN, config, episodes[0], joints=False)
    card = _card(config, conventions, joints=False)
    with pytest.raises(
        CardConventionError, match=rf"^foreign\.json, field 'conventions\.{field}': undetermined"
    ):
        card_to_native(card, "foreign.json", config, record, task="pick", session=0, episode_id=0)


def test_undetermined_rate_without_timestamps_is_refused(arms) -> None:
    config, episodes = arms["panda"]
    card = _card(
        config,
        dataclasses.replace(FOREIGN, control_hz=cv.Undetermined("no timestamps")),
        joints=False,
    )
    record = _record(FOREIGN, config, episodes[0], joints=False)
    with pytest.raises(CardConventionError, match=r"field 'conventions.control_hz': undetermined"):
        card_to_native(card, "foreign.json", config, record, task="pick", session=0, episode_id=0)


def test_missing_feature_names_the_card_key(arms) -> None:
    config, episodes = arms["panda"]
    record = _record(FOREIGN, config, episodes[0], joints=False)
    arrays = {k: v for k, v in record.arrays.items() if k != "obs/grip"}
    from xembody.errors import RecordingError

    with pytest.raises(RecordingError, match=r"field 'keys.state': feature 'obs/grip' is not in"):
        card_to_native(
            _card(config, FOREIGN, joints=False), "foreign.json", config,
            dataclasses.replace(record, arrays=arrays), task="pick", session=0, episode_id=0,
        )  # fmt: skip


def test_face_value_card_keeps_the_foreign_numbers(arms) -> None:
    """xdemo's own card on foreign data: the foreign action is taken as xdemo's stored action
    (the naive pooling of the end-to-end experiment), the inverted gripper as an opening."""
    config, episodes = arms["panda"]
    foreign = dataclasses.replace(FOREIGN, state=cv.Conventions.common().state)
    record = _record(foreign, config, episodes[0], joints=False)
    arrays = dict(record.arrays)
    arrays["obs/state"] = np.concatenate([arrays.pop("obs/pose"), arrays.pop("obs/grip")], axis=1)
    naive = dataclasses.replace(
        xdemo_card([config], "naive"), keys=CardKeys(state=("obs/state",), action=("act",))
    )
    native = card_to_native(
        naive, "naive.json", config, dataclasses.replace(record, arrays=arrays),
        task="pick", session=0, episode_id=0,
    )  # fmt: skip
    given = arrays["act"]
    np.testing.assert_allclose(native.common_action[:-1, :3], given[:-1, :3], atol=1e-9)
    np.testing.assert_allclose(native.common_action[:, 6], given[:, 6], atol=1e-12)
    state, action = _clean(config, episodes[0])
    assert native.state is not None
    np.testing.assert_allclose(native.state, state, atol=1e-6)  # the state was common already
    assert np.abs(native.common_action[:-1, :6] - action[:-1, :6]).max() > 0.1  # the action not


def test_xdemo_builds_own_card_ingests_the_build_back(tmp_path: Path) -> None:
    """One format for the three uses: the embodiment.json every build carries is an ingest card
    for that build (RLDS read by the audit's reader), and the ingested joints are the build's."""
    from validate_recordings import write_task_recordings

    from xembody.collect.recording import list_recordings, read_recording
    from xembody.interchange.ingest import ingest_card
    from xembody.normalize.card import CARD_FILE, load_card
    from xembody.rlds.build import build
    from xembody.rlds.version import XDEMO_VERSION

    config = load_registry()["panda"]
    raw = tmp_path / "raw"
    write_task_recordings(raw, [config], sessions=1, episodes=2, steps=30)
    build(raw, data_dir=tmp_path / "tfds", configs=["panda"], image_size=None)
    version = tmp_path / "tfds" / "xdemo" / "panda" / XDEMO_VERSION
    card = load_card(version / CARD_FILE)
    assert card.keys.joints == "observation/joint_state" and card.robots[0].name == "panda"
    back = tmp_path / "back"
    summary = ingest_card(version / CARD_FILE, version, back, task="pick", session=0)
    assert summary.num_episodes == 2
    originals = [e for p in list_recordings(raw) for e in read_recording(p, images=False)]
    again = [e for p in list_recordings(back) for e in read_recording(p, images=False)]
    assert len(again) == len(originals)
    paired = []
    for after in again:  # TFDS keeps its own episode order: pair each with its original
        steps = after.num_steps  # the build keeps the executed steps (xdemo 3.0.0)
        before = min(
            originals,
            key=lambda e: (
                float(np.abs(e.joint_positions[:steps] - after.joint_positions).max())
                if e.num_steps >= steps
                else np.inf
            ),
        )
        paired.append(before.meta.episode_id)
        assert after.has_joints
        np.testing.assert_allclose(after.joint_positions, before.joint_positions[:steps], atol=1e-6)
        np.testing.assert_allclose(
            after.common_action[: steps - 1, 6], before.common_action[: steps - 1, 6], atol=1e-6
        )
    assert sorted(paired) == sorted(e.meta.episode_id for e in originals)
