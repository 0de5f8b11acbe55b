"""The raw reader: the native HDF5 recordings of ``xembody collect`` as validation episodes.

Every ``<raw>/<robot>/<task>/session_<k>.h5`` episode is read with
:func:`xembody.collect.recording.read_episode` (an episode it refuses, for NaN, a wrong shape or
non-increasing time, is reported by ``structure.readable``, the others still checked). State and
action are what ``xembody build`` would store: :func:`xembody.rlds.convert.convert_numeric` (URDF FK
of the joints, the achieved motion, the commanded gripper opening, scaled and clipped). Joints,
``raw_action``, object state, timestamps, reward, the instruction and the camera frames are as
recorded; cameras are named ``image`` / ``wrist_image`` as the build names them.

Not in a recording, so not applicable: the TFDS feature spec, splits, statistics files, per-step
``is_first``/``is_last``/``is_terminal`` and the per-episode metadata of a build; and every check
that compares a stored state or action with the joints (here both are derived from the joints,
so such a comparison could not fail). End-effector-only episodes (ingested through a card) are
the exception: their state and action are stored, not derived, so a directory that holds one
provides ``stored_state`` and ``stored_action``; their joint state is absent.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from xembody.errors import XEmbodyError
from xembody.validate.episodes import (
    PROVIDES,
    EpisodeData,
    LoadedDataset,
    image_summary,
    padded_summary,
)

if TYPE_CHECKING:
    from xembody.collect.recording import RecordingHeader

#: Data kinds a recording does not hold (see the module docstring).
LACKS = frozenset(
    {
        "features",
        "splits",
        "statistics",
        "consumer_statistics",
        "step_flags",
        "terminal",
        "episode_metadata",
        "stored_state",
        "stored_action",
    }
)


@dataclass(frozen=True)
class RawReader:
    """An :class:`~xembody.validate.episodes.EpisodeReader` of a raw recording directory."""

    raw_dir: Path
    registry: str | os.PathLike[str] | None = None
    source: str = "raw"

    def read(self, progress: bool = False) -> LoadedDataset:
        from xembody._progress import progress_bar
        from xembody.collect.recording import (
            executed_episode,
            list_recordings,
            read_episode,
            read_header,
        )
        from xembody.rlds.convert import convert_numeric, third_person_camera, wrist_camera
        from xembody.robots.registry import load_registry

        registry = load_registry(self.registry)
        root = Path(self.raw_dir)
        episodes: list[EpisodeData] = []
        unreadable: list[str] = []
        cameras_seen = False
        stored = False
        headers: list[
            tuple[Path, RecordingHeader | str]
        ] = []  # (file, its header or why it is unreadable)
        for path in list_recordings(root):
            try:
                headers.append((path, read_header(path)))
            except XEmbodyError as exc:
                headers.append((path, str(exc)))
        total = sum(len(h.episode_ids) for _, h in headers if not isinstance(h, str))
        bar = progress_bar(total, "validate: reading", "ep", enabled=progress)
        for path, header in headers:
            if isinstance(header, str):
                unreadable.append(header)
                continue
            for episode_id in header.episode_ids:
                bar.update(1)
                try:
                    # the steps a build stores (the pose after the last action known)
                    ep = executed_episode(read_episode(path, episode_id, images=True, sim=False))
                    meta = ep.meta
                    config = registry.get(meta.robot)
                    converted = convert_numeric(config, ep) if config is not None else None
                except XEmbodyError as exc:
                    unreadable.append(str(exc))
                    continue
                steps: dict[str, np.ndarray] = {}
                steps.update(padded_summary("raw_action", ep.raw_action))
                steps.update(padded_summary("object_state", ep.object_state))
                named = {
                    "image": third_person_camera(ep.images),
                    "wrist_image": wrist_camera(ep.images),
                }
                for camera, name in named.items():
                    if name is not None:
                        cameras_seen = True
                        steps.update(image_summary(camera, ep.images[name]))
                T = ep.num_steps
                stored |= not ep.has_joints
                episodes.append(
                    EpisodeData(
                        split="raw",
                        metadata={
                            "embodiment": meta.robot,
                            "task": meta.task,
                            "episode_id": meta.key,
                            "session_id": meta.session_id,
                            "success": meta.success,
                            "terminated": meta.terminated,
                            "start": meta.start,
                            "dof": ep.dof,
                            "has_image": named["image"] is not None,
                            "has_wrist_image": named["wrist_image"] is not None,
                            "has_joint_state": ep.has_joints,
                            "final_joint_state": ep.final_joint_positions,
                        },
                        state=None if converted is None else converted.state,
                        joint_state=ep.joint_positions if ep.has_joints else None,
                        joint_state_mask=None,
                        action=None if converted is None else converted.action,
                        reward=ep.reward,
                        discount=None,
                        is_first=None,
                        is_last=None,
                        is_terminal=None,
                        timestamp=ep.timestamps,
                        language=np.array([meta.instruction] * T, dtype=object),
                        steps=steps,
                    )
                )
        bar.close()
        lacks = LACKS | (frozenset() if cameras_seen else {"images"})
        if stored:
            lacks -= {"stored_state", "stored_action"}
        return LoadedDataset(
            name=str(root),
            config="raw",
            version_dir=root,
            split="all",
            episodes=tuple(episodes),
            features={},
            split_ids={},
            metadata={},
            statistics=None,
            consumer_statistics=None,
            source=self.source,
            provides=frozenset(PROVIDES) - lacks,
            unreadable=tuple(unreadable),
        )


__all__ = ["LACKS", "RawReader"]
