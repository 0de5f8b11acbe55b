"""The LeRobot reader: a ``xembody export lerobot`` directory as validation episodes.

Reads the LeRobotDataset v3.0 layout of :mod:`xembody.interchange.lerobot_format` (pyarrow and
PIL only, no TensorFlow, no lerobot): frames from ``data/``, one episode per ``meta/episodes`` row,
the xdemo metadata and split lists from ``meta/xembody.json``. What each check reads:

- ``observation.state`` / ``observation.joint_state`` / ``joint_state_mask`` / ``action`` /
  ``raw_action`` / ``observation.environment_state`` / ``next.reward`` / ``is_terminal`` /
  ``timestamp``: as stored (float32);
- step flags: ``is_first`` = ``frame_index == 0``, ``is_last`` = ``next.done``;
- language: the frame's task (``task_index`` -> ``meta/tasks.parquet``);
- episode metadata: the ``xembody/...`` columns of the episodes table;
- images: each PNG frame decoded (shape, peak, mean);
- export format 2: each episode's terminal step from ``meta/xembody_terminal.parquet`` put back
  (:func:`~xembody.interchange.lerobot_format.restore_terminal_steps`), so the checks see the
  ``xdemo`` steps the export came from.

Not in an export, so not applicable: the TFDS feature spec and the two xdemo statistics files
(LeRobot's own ``meta/stats.json`` has another layout), and the per-step discount.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from xembody.errors import DatasetError
from xembody.validate.episodes import (
    PROVIDES,
    EpisodeData,
    LoadedDataset,
    image_summary,
    padded_summary,
)

#: Data kinds an export cannot hold (see the module docstring).
LACKS = frozenset({"features", "statistics", "consumer_statistics"})
_PREFIX = "xembody/"


@dataclass(frozen=True)
class LeRobotReader:
    """An :class:`~xembody.validate.episodes.EpisodeReader` of a LeRobot export at ``root``."""

    root: Path
    source: str = "lerobot"

    def read(self, progress: bool = False) -> LoadedDataset:
        from xembody._progress import tracked
        from xembody.interchange import lerobot_format as lr

        root = Path(self.root)
        info = lr.read_info(root)
        features: dict[str, Any] = info["features"]
        meta_path = root / lr.XEMBODY_META_PATH
        if not meta_path.is_file():
            raise DatasetError(
                f"{root}: {lr.XEMBODY_META_PATH} not found (not written by 'xembody export "
                "lerobot'; only xembody exports can be validated)"
            )
        try:
            xmeta = json.loads(meta_path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise DatasetError(f"{meta_path}: invalid JSON ({exc})") from None
        data = lr.read_parquet_dir(root, "data")
        rows = sorted(
            lr.read_parquet_dir(root, lr.EPISODES_DIR).to_pylist(),
            key=lambda r: int(r["episode_index"]),
        )
        tasks = lr.read_tasks(root)
        for required in ("episode_index", "frame_index"):
            if required not in data.column_names:
                raise DatasetError(f"{root}/data: column {required!r} missing")
        data, _ = lr.restore_terminal_steps(root, data, rows, xmeta)
        cameras = [k for k, v in features.items() if v.get("dtype") == "image"]
        episode_column = lr.column_array(data, "episode_index").astype(np.int64)
        order = np.argsort(episode_column, kind="stable")
        sorted_ids = episode_column[order]
        split_of = {
            int(i): split for split, ids in dict(xmeta.get("splits") or {}).items() for i in ids
        }

        def column(name: str, frames: np.ndarray) -> np.ndarray | None:
            if name not in features or name not in data.column_names:
                return None
            return lr.column_array(data, name, frames)

        episodes: list[EpisodeData] = []
        unreadable: list[str] = []
        ids: dict[int, str] = {}
        for row in tracked(rows, len(rows), "validate: reading", "ep", enabled=progress):
            index = int(row["episode_index"])
            where = f"{root}, episode {index}"
            lo, hi = np.searchsorted(sorted_ids, [index, index + 1])
            frames = order[lo:hi]
            if frames.size == 0:
                unreadable.append(f"{where}: no frames in data/")
                continue
            frame_index = lr.column_array(data, "frame_index", frames).astype(np.int64)
            frames = frames[np.argsort(frame_index, kind="stable")]
            frame_index = np.sort(frame_index)
            metadata = {k[len(_PREFIX) :]: v for k, v in row.items() if k.startswith(_PREFIX)}
            ids[index] = str(metadata.get("episode_id", index))
            steps: dict[str, np.ndarray] = {}
            for key, name in (
                ("raw_action", "raw_action"),
                ("object_state", "observation.environment_state"),
            ):
                values = column(name, frames)
                if values is not None:
                    steps.update(padded_summary(key, values))
            try:
                for key in cameras:
                    camera = key.rsplit(".", 1)[-1]
                    cells = data.column(key).take(frames).to_pylist()
                    pixels = np.stack(
                        [lr.decode_image(c["bytes"], f"{where}, {key}") for c in cells]
                    )
                    steps.update(image_summary(camera, pixels))
            except DatasetError as exc:
                unreadable.append(str(exc))
                continue
            task_index = column("task_index", frames)
            language = None
            if task_index is not None:
                language = np.array(
                    [tasks.get(int(t), "") for t in task_index.reshape(-1)], dtype=object
                )

            def flat(values: np.ndarray | None) -> np.ndarray | None:
                return None if values is None else values.reshape(len(values), -1)[:, 0]

            done = flat(column("next.done", frames))
            terminal = flat(column("is_terminal", frames))
            episodes.append(
                EpisodeData(
                    split=split_of.get(index, str(metadata.get("split", "?"))),
                    metadata=metadata,
                    state=column("observation.state", frames),
                    joint_state=column("observation.joint_state", frames),
                    joint_state_mask=_bool(column("joint_state_mask", frames)),
                    action=column("action", frames),
                    reward=flat(column("next.reward", frames)),
                    discount=None,
                    is_first=frame_index == 0,
                    is_last=_bool(done),
                    is_terminal=_bool(terminal),
                    timestamp=flat(column("timestamp", frames)),
                    language=language,
                    steps=steps,
                )
            )
        split_ids = {
            split: tuple(ids[int(i)] for i in members if int(i) in ids)
            for group in ("splits", "split_views")
            for split, members in dict(xmeta.get(group) or {}).items()
        }
        source = str(xmeta.get("source", "xdemo/?"))
        lacks = LACKS | (frozenset() if cameras else {"images"})
        return LoadedDataset(
            name=str(root),
            config=source.split("/", 1)[-1],
            version_dir=root,
            split="all",
            episodes=tuple(episodes),
            features={},
            split_ids=split_ids,
            metadata=dict(xmeta.get("xdemo_metadata") or {}),
            statistics=None,
            consumer_statistics=None,
            declared_splits=tuple(dict(xmeta.get("splits") or {})),
            source=self.source,
            provides=frozenset(PROVIDES) - lacks,
            unreadable=tuple(unreadable),
        )


def _bool(values: np.ndarray | None) -> np.ndarray | None:
    return None if values is None else np.asarray(values, dtype=bool)


__all__ = ["LACKS", "LeRobotReader"]
