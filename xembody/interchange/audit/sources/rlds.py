"""A TFDS/RLDS builder directory of any builder name, read as a consumer reads it.

The version directory is opened with ``tfds.builder_from_directory`` (what ``tfds.load`` does for
a dataset whose code is not imported), every split in order. Each episode's ``steps`` are batched
into one tensor per field inside the TF pipeline; image features are never decoded
(``SkipDecoding``) and not read. Fields are named by their path below ``steps``
(``observation/state``, ``action``, ``action/world_vector``); ``is_first``/``is_last``/
``is_terminal`` are kept. This module imports TensorFlow inside its functions only.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from xembody.errors import DatasetError
from xembody.interchange.audit.sources import Episodes, RawSource, find_builder_dir, numeric

_TEXT_DTYPES = ("string",)
#: Steps per batch read from the TF pipeline.
_BATCH = 4096


def open_rlds(root: Path) -> RawSource:
    """The :class:`RawSource` of the builder directory at or below ``root``."""
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    try:
        import tensorflow_datasets as tfds
    except ImportError:
        raise DatasetError(
            f"{root}: reading a TFDS/RLDS dataset needs TensorFlow Datasets (pip install "
            "'xembody[rlds]')"
        ) from None
    version_dir = find_builder_dir(root)
    if version_dir is None:
        raise DatasetError(f"{root}: no TFDS builder directory (dataset_info.json) found")
    try:
        builder = tfds.builder_from_directory(str(version_dir))
    except Exception as exc:  # TFDS raises many types for a broken directory
        raise DatasetError(f"{version_dir}: TFDS cannot open it: {exc}") from None
    features = builder.info.features
    if "steps" not in features:
        raise DatasetError(
            f"{version_dir}, field 'steps': not an RLDS dataset (features {sorted(features)})"
        )
    step_info = _flatten(features["steps"].feature.get_tensor_info())
    images = {k for k, (shape, dtype) in step_info.items() if dtype == "uint8" and len(shape) >= 2}
    fields = {
        k: shape for k, (shape, dtype) in step_info.items()
        if k not in images and dtype not in _TEXT_DTYPES and len(shape) <= 1
    }  # fmt: skip
    splits = list(builder.info.splits.keys())
    total = sum(int(builder.info.splits[s].num_examples) for s in splits)

    def read() -> Episodes:
        import tensorflow as tf

        decoders = _skip(features["steps"].feature, images, tfds)
        for split in splits:
            ds = builder.as_dataset(
                split=split, shuffle_files=False, decoders={"steps": decoders} if decoders else None
            )
            # every step of the split in one stream, tagged with its episode, read in batches
            steps = ds.enumerate().flat_map(
                lambda i, ep: ep["steps"].map(lambda s, i=i: (i, _select(s, fields)))
            )
            pending: dict[str, list[np.ndarray]] = {k: [] for k in fields}
            current = None
            try:
                for index, batch in tfds.as_numpy(steps.batch(_BATCH)):
                    for e in np.unique(index):
                        rows = index == e
                        if current is not None and e != current:
                            yield _episode(version_dir, split, current, pending)
                            pending = {k: [] for k in fields}
                        current = int(e)
                        for k in fields:
                            pending[k].append(np.asarray(batch[k])[rows])
            except tf.errors.OpError as exc:
                raise DatasetError(
                    f"{version_dir}: reading split {split!r} failed: {exc.message.splitlines()[0]}"
                ) from None
            if current is not None:
                yield _episode(version_dir, split, current, pending)

    return RawSource(version_dir, "rlds", fields, read, num_episodes=total)


def _episode(
    version_dir: Path, split: str, index: int, pending: dict[str, list[np.ndarray]]
) -> tuple[str, dict[str, np.ndarray]]:
    where = f"{version_dir}, {split}[{index}]"
    arrays = {}
    for key, parts in pending.items():
        value = numeric(where, key, np.concatenate(parts))
        if value is not None:
            arrays[key] = value
    return where, arrays


def _flatten(info: Any, prefix: str = "") -> dict[str, tuple[tuple[int, ...], str]]:
    from collections.abc import Mapping

    out: dict[str, tuple[tuple[int, ...], str]] = {}
    if isinstance(info, Mapping):
        for key, value in info.items():
            out.update(_flatten(value, f"{prefix}{key}/"))
        return out
    import numpy as np

    shape = tuple(int(d) if d is not None else -1 for d in info.shape)
    dtype = np.dtype(info.np_dtype)
    out[prefix.rstrip("/")] = (shape, "string" if dtype.kind == "O" else dtype.name)
    return out


def _select(step: Any, fields: dict[str, tuple[int, ...]]) -> dict[str, Any]:
    out = {}
    for key in fields:
        value = step
        for part in key.split("/"):
            value = value[part]
        out[key] = value
    return out


def _skip(feature: Any, images: set[str], tfds: Any, prefix: str = "") -> dict[str, Any]:
    """A ``decoders`` tree that skips every image feature."""
    out: dict[str, Any] = {}
    for key, sub in feature.items() if hasattr(feature, "items") else []:
        path = f"{prefix}{key}"
        if path in images:
            out[key] = tfds.decode.SkipDecoding()
        elif hasattr(sub, "items"):
            inner = _skip(sub, images, tfds, path + "/")
            if inner:
                out[key] = inner
    return out


__all__ = ["open_rlds"]
