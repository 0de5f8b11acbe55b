"""``ingest --card``: a dataset in the conventions an embodiment card states -> native episodes.

One :class:`CardRecord` (an episode's arrays by feature key, as a source reader yields them) and
the card give one native :class:`~xembody.collect.recording.Episode` of the card's robot:

- the card's ``keys`` name the features; each vector (state, action) is its keys' arrays
  concatenated in order. A key the source lacks is refused, naming the card field and the keys
  the source has;
- the card's ``conventions`` convert them (:func:`xembody.normalize.conventions.to_common`,
  :func:`~xembody.normalize.conventions.action_motion`): canonical TCP poses, the finger gap, the
  commanded opening and the motion each action commands. A convention the conversion needs that
  the card leaves undetermined is refused with its field's name (``conventions.action.rotation:
  undetermined (...)``), before anything is written: ingest never guesses;
- **with joints** (``keys.joints``): a joint recording as plain ingest makes it
  (:func:`xembody.interchange.convert.to_native`: joints by the card robot's names, resampled to
  the robot's rate), the gripper from ``keys.gripper_joints`` or else the card-converted gap (the
  registry's linear width map, as plain ingest maps a width), the command from the
  card-converted opening;
- **end-effector only** (no ``keys.joints``): the state is the card-converted pose and gap, the
  joint state is absent (zero-column joint arrays, ``Episode.state``), and the action is the
  motion the card-decoded action commands, scaled by xdemo's fixed bounds (0.05 m, 0.5 rad) and
  not clipped (the builder clips). Off the robot's control grid, poses are resampled (slerp) and
  the motion is then the resampled poses' own (a delta over 0.1 s is not one over 0.05 s);
  gripper, images, reward and raw action are held. Rows no action commands (the last step, the
  ends of a lag) are zero motion with the latest commanded opening.

``raw_action`` keeps the source's action vector as given.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from xembody.collect.recording import Episode, EpisodeMeta
from xembody.errors import ConfigError, RecordingError
from xembody.interchange.source import EpisodeFacts
from xembody.normalize.card import EmbodimentCard
from xembody.normalize.conventions import (
    CommonEpisode,
    ForeignEpisode,
    action_motion,
    is_determined,
    to_common,
)
from xembody.robots.config import RobotConfig

#: xdemo's stored action scale per dimension (docs/conventions.md, "7-D action").
_BOUNDS = np.array([0.05, 0.05, 0.05, 0.5, 0.5, 0.5])


@dataclass(frozen=True, eq=False)
class CardRecord(EpisodeFacts):
    """One episode as a source holds it: ``arrays[key]  # (T, d)`` float64 by feature key, and
    what the source says about the episode (:class:`EpisodeFacts`)."""

    where: str
    arrays: Mapping[str, np.ndarray]
    images: Mapping[str, np.ndarray] = field(default_factory=dict)
    reward: np.ndarray | None = None


class CardConventionError(ConfigError):
    """The card cannot convert the data: a needed convention is undetermined or does not fit."""


def _vector(record: CardRecord, keys: tuple[str, ...], field_name: str) -> np.ndarray | None:
    if not keys:
        return None
    parts = []
    for key in keys:
        if key not in record.arrays:
            raise RecordingError(
                f"{record.where}, field {field_name!r}: feature {key!r} is not in the source "
                f"(it has {sorted(record.arrays)})"
            )
        value = np.asarray(record.arrays[key], dtype=np.float64)
        parts.append(value[:, None] if value.ndim == 1 else value.reshape(len(value), -1))
    lengths = {len(p) for p in parts}
    if len(lengths) != 1:
        raise RecordingError(
            f"{record.where}, field {field_name!r}: the features {list(keys)} have different "
            f"lengths {sorted(lengths)}"
        )
    out = np.concatenate(parts, axis=1)
    if not np.all(np.isfinite(out)):
        row = int(np.argwhere(~np.isfinite(out))[0][0])
        raise RecordingError(
            f"{record.where}, field {field_name!r}: expected finite numbers, found NaN or inf at "
            f"sample {row}"
        )
    return out


def foreign_episode(card: EmbodimentCard, record: CardRecord) -> ForeignEpisode:
    """The card's vectors of ``record`` (``keys`` concatenated), shapes checked against the
    conventions' sizes."""
    keys = card.keys
    state = _vector(record, keys.state, "keys.state")
    action = _vector(record, keys.action, "keys.action")
    assert action is not None  # keys.action is never empty
    joints = None
    if keys.joints is not None:
        joints = _vector(record, (keys.joints,), "keys.joints")
    timestamps = None
    if keys.timestamps is not None:
        stamps = _vector(record, (keys.timestamps,), "keys.timestamps")
        assert stamps is not None
        timestamps = stamps[:, 0]
    steps = len(action)
    conventions = card.conventions
    for name, value, size in (
        ("state", state, conventions.state.size),
        ("action", action, conventions.action.size),
    ):
        if value is None:
            continue
        if value.shape != (steps, size):
            raise RecordingError(
                f"{record.where}, field 'keys.{name}': expected {steps} x {size} values "
                f"(conventions.{name}.size), found {value.shape[0]} x {value.shape[1]}"
            )
    for name, value in (("joints", joints), ("timestamps", timestamps)):
        if value is not None and len(value) != steps:
            raise RecordingError(
                f"{record.where}, field 'keys.{name}': expected {steps} rows (one per action), "
                f"found {len(value)}"
            )
    if steps == 0:
        raise RecordingError(f"{record.where}, field 'keys.action': no samples")
    return ForeignEpisode(state, action, joints, timestamps)


def _converted(card_where: str, make: object) -> object:
    """Run a conversion; a convention it needs that does not fit names the card field."""
    try:
        return make()  # type: ignore[operator]
    except RecordingError:
        raise
    except ConfigError as exc:
        text = str(exc)
        dotted, sep, rest = text.partition(": ")
        if sep and " " not in dotted:
            raise CardConventionError(
                f"{card_where}, field 'conventions.{dotted}': {rest}"
            ) from None
        raise CardConventionError(f"{card_where}: {text}") from None


def _times(
    card: EmbodimentCard, card_where: str, foreign: ForeignEpisode, where: str
) -> np.ndarray:
    from xembody.normalize.resample import check_timestamps

    if foreign.timestamps is not None:
        try:
            return check_timestamps(foreign.timestamps)
        except RecordingError as exc:
            raise RecordingError(f"{where}, field 'keys.timestamps': {exc}") from None
    rate = card.conventions.control_hz
    if not is_determined(rate):
        raise CardConventionError(
            f"{card_where}, field 'conventions.control_hz': undetermined "
            f"({getattr(rate, 'reason', '')}) and the card names no timestamps; set the rate in "
            "the card"
        )
    return np.arange(foreign.num_steps, dtype=np.float64) / float(rate)  # type: ignore[arg-type]


def object_state(card: EmbodimentCard, record: CardRecord) -> np.ndarray | None:
    """``keys.object_state`` of the record (copied as is), or None."""
    key = card.keys.object_state
    return None if key is None else _vector(record, (key,), "keys.object_state")


def common_of(
    card: EmbodimentCard, card_where: str, config: RobotConfig, record: CardRecord
) -> tuple[ForeignEpisode, CommonEpisode]:
    """The record's foreign vectors and their common-convention episode (poses, gap, opening)."""
    foreign = foreign_episode(card, record)
    common = _converted(card_where, lambda: to_common(card.conventions, foreign, config))
    assert isinstance(common, CommonEpisode)
    return foreign, common


def card_to_native(
    card: EmbodimentCard,
    card_where: str,
    config: RobotConfig,
    record: CardRecord,
    *,
    task: str,
    session: int,
    episode_id: int,
    instruction: str = "",
    expert: str = "ingest:card",
    start: str = "native",
) -> Episode:
    """The native episode of ``record`` (see the module docstring); ``start``: how the robot was
    placed at reset (docs/conventions.md, "Task geometry"), which the data does not say."""
    foreign, common = common_of(card, card_where, config, record)
    where = record.where
    if common.gripper_open is None:
        raise CardConventionError(
            f"{card_where}, field 'conventions.action.gripper.index': the action has no "
            "gripper column (null); xdemo stores the commanded opening"
        )
    t = _times(card, card_where, foreign, where)
    read = _Read(card, config, record, foreign, common, t)
    fields = dict(task=task, session=session, episode_id=episode_id, instruction=instruction,
                  expert=expert, start=start)  # fmt: skip
    if foreign.joints is not None:
        return _with_joints(read, **fields)
    if common.gripper_width is None:
        raise CardConventionError(
            f"{card_where}, field 'conventions.state.gripper.index': the state has no gripper "
            "column (null) and the card names no joints; an end-effector-only episode needs the "
            "finger gap"
        )
    motion = _converted(card_where, lambda: action_motion(card.conventions, foreign, common.poses))
    assert isinstance(motion, tuple)
    dp, R_delta, valid = motion
    return _end_effector_only(read, dp, R_delta, valid, **fields)


def _meta(
    config: RobotConfig, record: CardRecord, reward: np.ndarray, **fields: object
) -> EpisodeMeta:
    from xembody.interchange.convert import outcome

    success, terminated = outcome(reward, record.success, record.terminated)
    return EpisodeMeta.for_robot(config, success=success, terminated=terminated, **fields)  # type: ignore[arg-type]


@dataclass(frozen=True, eq=False)
class _Read:
    """One record as read through its card: ``foreign`` and ``common`` (:func:`common_of`),
    ``t  # (T,)`` its sample times (s)."""

    card: EmbodimentCard
    config: RobotConfig
    record: CardRecord
    foreign: ForeignEpisode
    common: CommonEpisode
    t: np.ndarray


def _with_joints(read: _Read, **fields: object) -> Episode:
    from xembody.interchange.convert import to_native
    from xembody.interchange.source import SourceEpisode

    card, config, record, foreign, common, t = (read.card, read.config, read.record,
                                                read.foreign, read.common, read.t)  # fmt: skip
    names = None
    for robot in card.robots:
        if robot.name == config.name and robot.joint_names:
            names = robot.joint_names
    assert foreign.joints is not None
    gripper_joints = None
    if card.keys.gripper_joints is not None:
        gripper_joints = _vector(record, (card.keys.gripper_joints,), "keys.gripper_joints")
    source = SourceEpisode(
        where=record.where,
        joint_positions=foreign.joints,
        joint_names=names,
        timestamps=t,
        gripper_qpos=gripper_joints,
        gripper_width=None if gripper_joints is not None else common.gripper_width,
        gripper_command=common.gripper_open,
        actions=foreign.action,
        reward=record.reward,
        object_state=object_state(card, record),
        images=record.images,
        success=record.success,
        terminated=record.terminated,
    )  # fmt: skip
    return to_native(config, source, **fields)  # type: ignore[arg-type]


def _end_effector_only(
    read: _Read, dp: np.ndarray, R_delta: np.ndarray, valid: np.ndarray, **fields: object
) -> Episode:
    from xembody.interchange.convert import on_grid
    from xembody.normalize.actions import actions_from_poses, encode_rotation_delta
    from xembody.normalize.state import state_quat_xyzw
    from xembody.robots.transforms import matrix_to_quat_xyzw

    card, config, record, foreign, common, t = (read.card, read.config, read.record,
                                                read.foreign, read.common, read.t)  # fmt: skip
    poses = np.asarray(common.poses, dtype=np.float64)
    width = np.asarray(common.gripper_width, dtype=np.float64)
    opening = np.asarray(common.gripper_open, dtype=np.float64)
    steps = poses.shape[0]
    sample = np.arange(steps)
    rate = config.control_hz
    motion = np.zeros((steps, 6))
    if on_grid(t, rate):
        motion[:, :3] = dp
        motion[:, 3:] = encode_rotation_delta(R_delta)
        motion[~valid] = 0.0
    else:
        from xembody.normalize.resample import resample

        # the sample index rides along as a held "gripper" column, as in plain ingest
        traj = resample(
            t, poses[:, :3, 3], matrix_to_quat_xyzw(poses[:, :3, :3]), sample.astype(np.float64),
            rate,
        )  # fmt: skip
        sample = np.rint(traj.gripper).astype(np.int64)
        from xembody.robots.transforms import quat_xyzw_to_matrix

        poses = np.tile(np.eye(4), (len(traj), 1, 1))
        poses[:, :3, :3] = quat_xyzw_to_matrix(traj.quats_xyzw)
        poses[:, :3, 3] = traj.positions
        steps = poses.shape[0]
        motion = np.zeros((steps, 6))
        if steps > 1:
            motion[:-1] = actions_from_poses(poses, opening[sample])[:, :6]
    state = np.empty((steps, 8))
    state[:, :3] = poses[:, :3, 3]
    state[:, 3:7] = state_quat_xyzw(poses[:, :3, :3])
    state[:, 7] = width[sample]
    action = np.empty((steps, 7))
    action[:, :6] = motion / _BOUNDS
    action[:, 6] = opening[sample]
    reward = np.zeros(steps) if record.reward is None else np.asarray(record.reward)[sample]
    objects = object_state(card, record)
    t_new = np.arange(steps, dtype=np.float64) / rate
    meta = _meta(config, record, reward, **fields)
    return Episode(
        meta=meta,
        joint_positions=np.zeros((steps, 0)),
        joint_velocities=np.zeros((steps, 0)),
        gripper_qpos=np.zeros((steps, 0)),
        raw_action=foreign.action[sample],
        common_action=action,
        timestamps=t_new,
        reward=reward,
        object_state=np.zeros((steps, 0)) if objects is None else objects[sample],
        images={cam: frames[sample] for cam, frames in record.images.items()},
        source=record.where,
        state=state,
    )


__all__ = ["CardConventionError", "CardRecord", "card_to_native", "common_of", "foreign_episode"]
