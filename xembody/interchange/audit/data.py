"""What the audit reads from a source: per-episode arrays, named, before any convention is known.

:class:`AuditEpisode` holds one episode's arrays as the source stores them (float64, one row per
step): the end-effector ``state`` (the columns of every state field, concatenated), the ``action``
(the columns of every action field), the ``joints`` (arm joints in the registered robot's order),
``gripper_joints`` and ``timestamps``. :class:`AuditData` is the whole source: its episodes, where
every column came from (``columns``), and the robot given for forward kinematics.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from xembody.errors import RecordingError

if TYPE_CHECKING:
    from xembody.robots.config import RobotConfig


@dataclass(frozen=True, eq=False)
class AuditEpisode:
    """One episode of ``T >= 2`` steps (``where`` names it in messages)."""

    where: str
    action: np.ndarray
    state: np.ndarray | None = None
    joints: np.ndarray | None = None
    gripper_joints: np.ndarray | None = None
    timestamps: np.ndarray | None = None

    def __post_init__(self) -> None:
        steps = int(np.shape(self.action)[0]) if np.ndim(self.action) else 0
        for name in ("action", "state", "joints", "gripper_joints", "timestamps"):
            value = getattr(self, name)
            if value is None:
                continue
            array = np.asarray(value, dtype=np.float64)
            if name == "timestamps":
                array = array.reshape(-1)
            elif array.ndim == 1:
                array = array[:, None]
            if array.shape[0] != steps:
                raise RecordingError(
                    f"{self.where}, field {name!r}: expected {steps} rows (one per action), "
                    f"found {array.shape[0]}"
                )
            bad = ~np.isfinite(array)
            if bad.any():
                step = int(np.argwhere(bad)[0][0])
                raise RecordingError(
                    f"{self.where}, field {name!r}: NaN or inf at step {step}; the audit needs "
                    "finite numbers"
                )
            object.__setattr__(self, name, array)
        if steps < 2:
            raise RecordingError(
                f"{self.where}, field 'action': {steps} step(s); the audit needs episodes of at "
                "least 2 steps (a state and the next one)"
            )

    @property
    def num_steps(self) -> int:
        return int(self.action.shape[0])


@dataclass(frozen=True, eq=False)
class AuditData:
    """A source's episodes and the provenance of their columns.

    ``columns[role]`` names, per column of that role (``state``, ``action``, ``joints``,
    ``gripper_joints``), the source field it came from (``observation/eef_pos[1]``). ``layout``:
    ``rlds``, ``lerobot`` or ``recordings``; ``fps``: a rate the source declares (or None);
    ``robot``: the registered robot for forward kinematics (or None).
    """

    source: str
    layout: str
    episodes: Sequence[AuditEpisode]
    columns: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    fps: float | None = None
    robot: RobotConfig | None = None

    @property
    def num_steps(self) -> int:
        return sum(e.num_steps for e in self.episodes)

    @property
    def has_state(self) -> bool:
        return bool(self.episodes) and self.episodes[0].state is not None

    @property
    def has_joints(self) -> bool:
        return bool(self.episodes) and self.episodes[0].joints is not None


__all__ = ["AuditData", "AuditEpisode"]
