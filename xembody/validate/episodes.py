"""The episode-reader interface: what every validation check reads, whatever the source.

A reader (:mod:`xembody.validate.readers`: ``tfds``, ``lerobot``, ``raw``) turns one source into a
:class:`LoadedDataset` of :class:`EpisodeData`; the checks are written once over these types.
Each source says which kinds of data it holds (:attr:`LoadedDataset.provides`, names from
:data:`PROVIDES`), and a check declares which it needs (:func:`xembody.validate.report.check`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

PRIMARY_SPLITS = ("train", "val", "test")

#: Kinds of data a source can hold (what a check may need):
PROVIDES: dict[str, str] = {
    "features": "TFDS feature spec (features.json)",
    "splits": "train/val/test split lists",
    "statistics": "xembody_statistics.json",
    "consumer_statistics": "dataset_statistics.json (Octo/OpenVLA layout)",
    "step_flags": "per-step is_first / is_last",
    "terminal": "per-step is_terminal",
    "language": "language instruction",
    "episode_metadata": "per-episode build metadata (dof, action_mask, padding widths)",
    "images": "camera frames",
    "state": "common state",
    "action": "common action",
    "stored_state": "state stored apart from the joints (a state derived from them would agree "
    "by construction)",
    "stored_action": "action stored apart from the joints",
    "joint_state": "joint positions",
    "timestamp": "timestamps",
    "raw_action": "robot-native command",
}


@dataclass(frozen=True, eq=False)
class EpisodeData:
    """One episode as a reader delivers it (any source).

    Arrays are per step (``T`` steps): ``state  # (T, 8) f32``, ``joint_state  # (T, J) f32`` (f64 in 1.0.0),
    ``joint_state_mask  # (T, J) bool`` (pooled configs; else None), ``action  # (T, 7) f32``,
    ``reward``/``discount  # (T,) f32``, ``is_first``/``is_last``/``is_terminal  # (T,) bool``,
    ``timestamp  # (T,) f32``, ``language  # (T,) str``. ``steps`` holds the remaining per-step
    summaries (``raw_action_len``, ``raw_action_finite``, ``raw_action_used`` (1 + the last
    non-zero column), the same for ``object_state``, ``image_shape  # (T, 3)``, ``image_max``, ``image_mean``, same for
    ``wrist_image``). A missing feature is ``None`` (reported by ``structure.features``, or
    the checks that need it are not applicable for the source: :attr:`LoadedDataset.provides`).
    """

    split: str
    metadata: Mapping[str, Any]
    state: np.ndarray | None
    joint_state: np.ndarray | None
    joint_state_mask: np.ndarray | None
    action: np.ndarray | None
    reward: np.ndarray | None
    discount: np.ndarray | None
    is_first: np.ndarray | None
    is_last: np.ndarray | None
    is_terminal: np.ndarray | None
    timestamp: np.ndarray | None
    language: np.ndarray | None
    steps: Mapping[str, np.ndarray] = field(default_factory=dict)

    @property
    def num_steps(self) -> int:
        for arr in (self.action, self.state, self.is_first, self.timestamp):
            if arr is not None:
                return int(arr.shape[0])
        return 0

    @property
    def embodiment(self) -> str:
        return str(self.metadata.get("embodiment", "?"))

    @property
    def task(self) -> str:
        return str(self.metadata.get("task", "?"))

    @property
    def episode_id(self) -> str:
        return str(self.metadata.get("episode_id", "?"))

    def where(self, step: int | None = None) -> str:
        """``<episode_id>`` or ``<episode_id> step <t>`` for messages."""
        return self.episode_id if step is None else f"{self.episode_id} step {int(step)}"


@dataclass(frozen=True, eq=False)
class LoadedDataset:
    """What a reader delivers: the episodes of one source and its side information.

    ``source``: ``tfds``, ``lerobot`` or ``raw``; ``version_dir``: the directory read (a TFDS
    version directory, a LeRobot export's root, a raw recording directory); ``provides``: the
    kinds of data the source holds (:data:`PROVIDES`); a check that needs one the source lacks is
    reported as not applicable.

    ``features``: flat ``{"steps/observation/state": (shape, dtype-name)}`` of the dataset;
    ``split_ids``: episode ids per split (all declared splits and the views of
    ``metadata.json`` ``split_views``); ``declared_splits``: the TFDS splits;
    ``metadata``: ``metadata.json``; ``statistics``: ``xembody_statistics.json`` with
    ``commanded_mask`` named ``mask`` (a 1.0.0 build: its ``dataset_statistics.json``), or None;
    ``consumer_statistics``: ``dataset_statistics.json`` when it is in the Octo/OpenVLA layout
    (2.0.0), else None.
    """

    name: str
    config: str
    version_dir: Path
    split: str
    episodes: tuple[EpisodeData, ...]
    features: Mapping[str, tuple[tuple[int | None, ...], str]]
    split_ids: Mapping[str, tuple[str, ...]]
    metadata: Mapping[str, Any]
    statistics: Mapping[str, Any] | None
    consumer_statistics: Mapping[str, Any] | None = None
    declared_splits: tuple[str, ...] = ()
    source: str = "tfds"
    provides: frozenset[str] = field(default_factory=lambda: frozenset(PROVIDES))
    #: ``"<where>: <why>"`` for each episode the reader could not read (``structure.readable``)
    unreadable: tuple[str, ...] = ()

    def by_embodiment(self) -> dict[str, list[EpisodeData]]:
        out: dict[str, list[EpisodeData]] = {}
        for ep in self.episodes:
            out.setdefault(ep.embodiment, []).append(ep)
        return dict(sorted(out.items()))


def padded_summary(key: str, values: np.ndarray) -> dict[str, np.ndarray]:
    """Per-step ``<key>_len``, ``<key>_finite`` and ``<key>_used`` (1 + the last non-zero
    column) of a ``(T, n)`` zero-padded feature: what the TFDS reader computes inside TF."""
    v = np.asarray(values, dtype=np.float64).reshape(len(values), -1)
    columns = np.arange(1, v.shape[1] + 1)
    used = (columns[None] * (v != 0)).max(axis=1, initial=0)
    return {
        f"{key}_len": np.full(v.shape[0], v.shape[1], dtype=np.int64),
        f"{key}_finite": np.all(np.isfinite(v), axis=1),
        f"{key}_used": used.astype(np.int64),
    }


def image_summary(camera: str, frames: np.ndarray) -> dict[str, np.ndarray]:
    """Per-step ``<camera>_shape  # (T, 3)``, ``<camera>_max`` and ``<camera>_mean`` of
    ``(T, H, W, 3) uint8`` frames (what the checks read instead of the pixels)."""
    f = np.asarray(frames)
    return {
        f"{camera}_shape": np.tile(np.array(f.shape[1:], dtype=np.int64), (f.shape[0], 1)),
        f"{camera}_max": f.reshape(f.shape[0], -1).max(axis=1, initial=0),
        f"{camera}_mean": f.reshape(f.shape[0], -1).mean(axis=1).astype(np.float32),
    }


class EpisodeReader(Protocol):
    """A source of episodes for validation (one adapter per source format)."""

    @property
    def source(self) -> str:
        """``tfds``, ``lerobot`` or ``raw``."""
        ...

    def read(self, progress: bool = False) -> LoadedDataset:
        """Every episode of the source, with its side information (``progress``: show the
        reading, :mod:`xembody._progress`)."""
        ...


__all__ = [
    "PRIMARY_SPLITS",
    "PROVIDES",
    "EpisodeData",
    "EpisodeReader",
    "LoadedDataset",
    "image_summary",
    "padded_summary",
]
