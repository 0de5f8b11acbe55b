"""A format-neutral episode read from a user recording, before it becomes a native episode.

Every reader in :mod:`xembody.interchange.ingest` produces :class:`SourceEpisode` objects: the
arrays exactly as the source holds them (its own joint order and names, its own rate), plus what
the source says about the episode. :func:`xembody.interchange.convert.to_native` turns one into a
native :class:`~xembody.collect.recording.Episode` of a registered robot.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from xembody.collect.recording import expect_finite, float_field, image_fields
from xembody.errors import RecordingError


@dataclass(frozen=True, eq=False, kw_only=True)
class EpisodeFacts:
    """What a source says about one episode (``None``: it does not say)."""

    success: bool | None = None
    terminated: bool | None = None
    task: str | None = None
    instruction: str | None = None
    session: int | None = None
    episode_id: int | None = None


@dataclass(frozen=True, eq=False)
class SourceEpisode(EpisodeFacts):
    """One episode of ``T`` samples as a source recording holds it.

    ``where``: a human-readable location (``<file>, demo_3``) used in every error message.
    ``joint_positions  # (T, n)`` with ``joint_names  # (n,)`` naming its columns (``None``: the
    source has no names; the columns are then taken in registry order and must number DoF).
    ``timestamps  # (T,)`` seconds (``None``: uniform at ``fps``). ``joint_velocities  # (T, n)``
    same columns as ``joint_positions`` (or ``None``). Gripper, any of: ``gripper_qpos  # (T, G)``
    native gripper joint positions, ``gripper_width  # (T,)`` finger gap in metres;
    ``gripper_command  # (T,)`` commanded opening in [0, 1] (1 = open). ``actions  # (T, A)``
    the source's own commands; ``reward  # (T,)``; ``object_state  # (T, K)``;
    ``images[camera]  # (T, H, W, 3) uint8`` upright. ``success``/``terminated``/``task``/
    ``instruction``/``session``/``episode_id``: :class:`EpisodeFacts`.
    ``final_joint_positions  # (n,)`` (same columns as ``joint_positions``) with
    ``final_gripper_qpos  # (G,)`` or ``final_gripper_width``: the pose the last action reached,
    ``final_object_state  # (K,)`` the objects then,
    where the source has it (``None``: the dataset stores the first ``T - 1`` steps,
    :func:`xembody.collect.recording.executed_episode`).
    """

    where: str
    joint_positions: np.ndarray
    joint_names: tuple[str, ...] | None = None
    timestamps: np.ndarray | None = None
    fps: float | None = None
    joint_velocities: np.ndarray | None = None
    gripper_qpos: np.ndarray | None = None
    gripper_width: np.ndarray | None = None
    gripper_command: np.ndarray | None = None
    actions: np.ndarray | None = None
    reward: np.ndarray | None = None
    object_state: np.ndarray | None = None
    images: Mapping[str, np.ndarray] = field(default_factory=dict)
    final_joint_positions: np.ndarray | None = None
    final_gripper_qpos: np.ndarray | None = None
    final_gripper_width: float | None = None
    final_object_state: np.ndarray | None = None

    def __post_init__(self) -> None:
        q = _floats(self.where, "joint_positions", self.joint_positions, 2)
        steps = q.shape[0]
        if steps == 0:
            raise RecordingError(f"{self.where}, field 'joint_positions': no samples")
        object.__setattr__(self, "joint_positions", q)
        if self.joint_names is not None:
            names = tuple(str(n) for n in self.joint_names)
            if len(names) != q.shape[1]:
                raise RecordingError(
                    f"{self.where}, field 'joint_names': {len(names)} names for "
                    f"{q.shape[1]} joint_positions columns"
                )
            object.__setattr__(self, "joint_names", names)
        for name, ndim in (
            ("timestamps", 1),
            ("joint_velocities", 2),
            ("gripper_qpos", 2),
            ("gripper_width", 1),
            ("gripper_command", 1),
            ("actions", 2),
            ("reward", 1),
            ("object_state", 2),
        ):
            value = getattr(self, name)
            if value is None:
                continue
            array = _floats(self.where, name, value, ndim)
            if array.shape[0] != steps:
                raise RecordingError(
                    f"{self.where}, field {name!r}: expected {steps} rows (one per "
                    f"joint_positions sample), found {array.shape[0]}"
                )
            object.__setattr__(self, name, array)
        if self.joint_velocities is not None and self.joint_velocities.shape != q.shape:
            raise RecordingError(
                f"{self.where}, field 'joint_velocities': expected shape {q.shape} (like "
                f"joint_positions), found {self.joint_velocities.shape}"
            )
        object.__setattr__(self, "images", image_fields(self.images, steps, self.where))
        if self.final_joint_positions is not None:
            final = _floats(self.where, "final_joint_positions", [self.final_joint_positions], 2)
            if final.shape[1] != q.shape[1]:
                raise RecordingError(
                    f"{self.where}, field 'final_joint_positions': {final.shape[1]} columns, "
                    f"joint_positions has {q.shape[1]}"
                )
            object.__setattr__(self, "final_joint_positions", final[0])
        if self.final_object_state is not None:
            objects = _floats(self.where, "final_object_state", [self.final_object_state], 2)
            object.__setattr__(self, "final_object_state", objects[0])
        if self.final_gripper_qpos is not None:
            grip = _floats(self.where, "final_gripper_qpos", [self.final_gripper_qpos], 2)
            object.__setattr__(self, "final_gripper_qpos", grip[0])

    @property
    def num_samples(self) -> int:
        return int(self.joint_positions.shape[0])


def _floats(where: str, name: str, value: object, ndim: int) -> np.ndarray:
    array = float_field(value, ndim, where, name, promote=True)
    expect_finite(where, name, array, unit="sample")
    return array


__all__ = ["EpisodeFacts", "SourceEpisode"]
