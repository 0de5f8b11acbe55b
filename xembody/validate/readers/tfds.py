"""The TFDS reader: an ``xdemo`` config read the way a consumer does, into per-episode arrays.

The version directory (``<data_dir>/xdemo/<config>/<version>``, found by
:func:`xembody.rlds.locate.locate`) is opened with
``tfds.builder_from_directory`` (what ``tfds.load`` does for a dataset whose code is not
imported), so what is validated is exactly what a consumer reads. Images are decoded step by step
inside the TF pipeline and reduced to their shape and pixel statistics; everything else is kept.
This module imports TensorFlow inside its functions only.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from xembody.errors import ConfigError, DatasetError
from xembody.rlds.locate import locate
from xembody.validate.episodes import PRIMARY_SPLITS, PROVIDES, EpisodeData, LoadedDataset

#: Splits that are subsets of others (read for the split checks, never validated twice). Since
#: xdemo 2.0.0 they are views (``metadata.json`` ``split_views``: TFDS slices); 1.0.0 declared
#: them as copied splits.
SUBSET_SPLITS = ("mini",)
SUBSET_PREFIX = "test_"
_STEP_BATCH = 1024


@dataclass(frozen=True)
class TfdsReader:
    """An :class:`~xembody.validate.episodes.EpisodeReader` of a built ``xdemo`` config."""

    name: str
    data_dir: str | os.PathLike[str] | None = None
    split: str = "all"
    source: str = "tfds"

    def read(self, progress: bool = False) -> LoadedDataset:
        return load_dataset(self.name, self.data_dir, self.split, progress=progress)


def flatten_tensor_info(
    info: Any, prefix: str = ""
) -> dict[str, tuple[tuple[int | None, ...], str]]:
    """``{"steps/action": ((7,), "float32")}`` from TFDS's nested ``get_tensor_info()``."""
    out: dict[str, tuple[tuple[int | None, ...], str]] = {}
    if isinstance(info, Mapping):
        for key, value in info.items():
            out.update(flatten_tensor_info(value, f"{prefix}{key}/"))
        return out
    import tensorflow as tf

    dtype = tf.as_dtype(info.tf_dtype).name
    out[prefix.rstrip("/")] = (tuple(info.shape), dtype)
    return out


def _step_summary(tf: Any, obs_keys: set[str], step_keys: set[str]) -> Any:
    """A ``tf.data`` map of one step to the arrays the checks use (images reduced)."""

    def fn(step: Any) -> dict[str, Any]:
        obs = step["observation"] if "observation" in step_keys else {}
        out: dict[str, Any] = {}
        for key in ("state", "joint_state", "joint_state_mask", "timestamp"):
            if key in obs_keys:
                out[key] = obs[key]
        for key in (
            "action",
            "reward",
            "discount",
            "is_first",
            "is_last",
            "is_terminal",
            "language_instruction",
        ):
            if key in step_keys:
                out[key] = step[key]
        for key, source, present in (
            ("raw_action", step, "raw_action" in step_keys),
            ("object_state", obs, "object_state" in obs_keys),
        ):
            if present:
                value = source[key]
                out[f"{key}_len"] = tf.shape(value)[0]
                out[f"{key}_finite"] = tf.reduce_all(tf.math.is_finite(value))
                # columns in use: 1 + the last non-zero column (zero padding beyond it)
                columns = tf.range(1, tf.shape(value)[0] + 1)
                used = columns * tf.cast(tf.not_equal(value, 0), tf.int32)
                out[f"{key}_used"] = tf.reduce_max(tf.concat([used, [0]], 0))
        for camera in ("image", "wrist_image"):
            if camera in obs_keys:
                pixels = tf.io.decode_image(obs[camera], expand_animations=False)
                out[f"{camera}_shape"] = tf.shape(pixels)
                out[f"{camera}_max"] = tf.reduce_max(pixels)
                out[f"{camera}_mean"] = tf.reduce_mean(tf.cast(pixels, tf.float32))
        return out

    return fn


def _read_json(path: Path) -> Any:
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{path}: not readable JSON ({exc})") from None


def _text(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    if isinstance(value, np.generic):
        return value.item()
    return value


def load_dataset(
    name: str,
    data_dir: str | os.PathLike[str] | None = None,
    split: str = "all",
    *,
    progress: bool = False,
) -> LoadedDataset:
    """Read ``name`` (``xdemo/<config>``) from ``data_dir``; ``split``: ``all`` or a split name;
    ``progress``: show the reading of the episodes (:mod:`xembody._progress`).

    ``all`` is the union of train, val and test (``mini`` and ``test_<robot>`` are views or, in
    1.0.0 builds, copied subsets, and are only read for their episode ids).
    """
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    import tensorflow as tf
    import tensorflow_datasets as tfds

    location = locate(name, data_dir)
    version_dir, config = location.path, location.config
    try:
        builder = tfds.builder_from_directory(str(version_dir))
    except Exception as exc:  # TFDS raises many types for a broken directory
        raise DatasetError(f"{name}: TFDS cannot open {version_dir}: {exc}") from None
    declared = list(builder.info.splits.keys())
    if split == "all":
        wanted = [s for s in declared if s in PRIMARY_SPLITS]
        if not wanted:
            wanted = [s for s in declared if s not in SUBSET_SPLITS]
    elif split in declared:
        wanted = [split]
    else:
        from xembody.errors import closest

        raise ConfigError(
            f"split: {name} has no split {split!r}{closest(split, declared)}; expected all or "
            f"one of {', '.join(declared)}"
        )
    features = flatten_tensor_info(builder.info.features.get_tensor_info())
    step_keys = {k.split("/")[1] for k in features if k.startswith("steps/")}
    obs_keys = {k.split("/")[2] for k in features if k.startswith("steps/observation/")}
    decoders: dict[str, Any] = {}
    cams = [c for c in ("image", "wrist_image") if c in obs_keys]
    if cams:
        decoders = {"steps": {"observation": {c: tfds.decode.SkipDecoding() for c in cams}}}
    summary = _step_summary(tf, obs_keys, step_keys)

    def batch_episode(ep: Any) -> dict[str, Any]:
        steps = ep["steps"].map(summary).batch(_STEP_BATCH)
        return {"steps": steps, "episode_metadata": ep.get("episode_metadata", {})}

    from xembody._progress import progress_bar

    total = sum(int(builder.info.splits[s].num_examples) for s in wanted)
    bar = progress_bar(total, "validate: reading", "ep", enabled=progress)
    episodes: list[EpisodeData] = []
    split_ids: dict[str, tuple[str, ...]] = {}
    for split_name in declared:
        if split_name in wanted:
            ds = builder.as_dataset(
                split=split_name, decoders=decoders or None, shuffle_files=False
            )
            ids = []
            try:
                for ep in tfds.as_numpy(ds.map(batch_episode)):
                    episode = _episode(split_name, ep)
                    episodes.append(episode)
                    ids.append(episode.episode_id)
                    bar.update(1)
            except tf.errors.OpError as exc:
                raise DatasetError(
                    f"{name}: reading split {split_name!r} failed: {exc.message.splitlines()[0]}"
                ) from None
            split_ids[split_name] = tuple(ids)
        else:
            ds = builder.as_dataset(
                split=split_name, decoders=decoders or None, shuffle_files=False
            )
            meta = ds.map(lambda ep: ep["episode_metadata"]["episode_id"])
            split_ids[split_name] = tuple(_text(v) for v in tfds.as_numpy(meta))
    bar.close()
    metadata = _read_json(version_dir / "metadata.json") or {}
    views = metadata.get("split_views") if isinstance(metadata, Mapping) else None
    for view, spec in dict(views or {}).items():
        if view in split_ids:
            continue
        split_ids[view] = _view_ids(name, builder, spec, decoders)
    from xembody.rlds.statistics import CONSUMER_FILE, XEMBODY_FILE, to_normalize_layout

    consumer = _read_json(version_dir / CONSUMER_FILE)
    statistics = _read_json(version_dir / XEMBODY_FILE)
    if statistics is None and isinstance(consumer, Mapping) and "embodiments" in consumer:
        statistics, consumer = consumer, None  # a 1.0.0 build: one file, xembody's layout
    statistics = to_normalize_layout(statistics)
    return LoadedDataset(
        name=location.name, config=config, version_dir=version_dir, split=split,
        episodes=tuple(episodes), features=features, split_ids=split_ids, metadata=metadata,
        statistics=statistics, consumer_statistics=consumer, declared_splits=tuple(declared),
        source="tfds", provides=frozenset(PROVIDES) - (frozenset() if cams else {"images"}),
    )  # fmt: skip


def _view_ids(name: str, builder: Any, spec: Any, decoders: Any) -> tuple[str, ...]:
    """Episode ids of one ``split_views`` entry: ``{"split": ..., "embodiment": ...}``."""
    import tensorflow_datasets as tfds

    where = f"{name}: metadata.json split_views entry {spec!r}"
    if not isinstance(spec, Mapping) or not isinstance(spec.get("split"), str):
        raise DatasetError(f"{where}: expected {{'split': <TFDS split>[, 'embodiment': <name>]}}")
    try:
        ds = builder.as_dataset(split=spec["split"], decoders=decoders or None, shuffle_files=False)
    except Exception as exc:  # TFDS raises ValueError/AssertionError for a bad slice
        raise DatasetError(
            f"{where}: not a readable split ({' '.join(str(exc).split())})"
        ) from None
    meta = ds.map(lambda ep: ep["episode_metadata"])
    robot = spec.get("embodiment")
    return tuple(
        _text(m["episode_id"])
        for m in tfds.as_numpy(meta)
        if robot is None or _text(m["embodiment"]) == robot
    )


def _episode(split: str, ep: Mapping[str, Any]) -> EpisodeData:
    parts = list(ep["steps"])  # batches of at most _STEP_BATCH steps
    if parts:
        steps = {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in parts[0]}
    else:
        steps = {}
    meta = {k: _text(v) for k, v in dict(ep.get("episode_metadata", {})).items()}

    def take(key: str) -> np.ndarray | None:
        value = steps.pop(key, None)
        return None if value is None else np.asarray(value)

    language = take("language_instruction")
    if language is not None:
        language = np.array([_text(v) for v in language], dtype=object)
    joint_state = take("joint_state")
    if meta.get("has_joint_state") is False:  # end-effector only: zeros, not a measurement
        joint_state = None
    return EpisodeData(
        split=split,
        metadata=meta,
        state=take("state"),
        joint_state=joint_state,
        joint_state_mask=take("joint_state_mask"),
        action=take("action"),
        reward=take("reward"),
        discount=take("discount"),
        is_first=take("is_first"),
        is_last=take("is_last"),
        is_terminal=take("is_terminal"),
        timestamp=take("timestamp"),
        language=language,
        steps={k: np.asarray(v) for k, v in steps.items()},
    )


__all__ = [
    "TfdsReader",
    "flatten_tensor_info",
    "load_dataset",
]
