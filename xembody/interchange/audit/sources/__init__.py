"""The sources ``xembody audit`` reads, each as named per-episode arrays.

A :class:`RawSource` is one dataset in one of three layouts (:data:`LAYOUTS`), with the per-step
shape of every field it holds (``fields``: ``{"observation/state": (8,)}``), the column names a
layout declares (``names``: LeRobot's feature ``names``), the rate it declares and an iterator
over its episodes (``(where, {field: (T, ...) array})``). :func:`open_source` picks the layout:

- ``rlds``: a TFDS builder directory of any builder name (``dataset_info.json`` and
  ``features.json``, or a directory above one): the Open X-Embodiment step layout
  ``steps/observation/<keys>``, ``steps/action`` (a tensor or a dict of tensors); needs the
  ``[rlds]`` extra (TensorFlow);
- ``lerobot``: a LeRobot v3 dataset directory (``meta/info.json``); pyarrow;
- ``recordings``: what ``xembody ingest`` reads: robomimic HDF5 (``data/demo_<N>``), the plain
  HDF5 layout (one group per episode) and NPZ files (one per episode), a file or a directory.

Images and videos are never decoded. Fields are matched to roles by
:mod:`~xembody.interchange.audit.sources.fields`.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from xembody.errors import ConfigError, DatasetError

LAYOUTS: tuple[str, ...] = ("rlds", "lerobot", "recordings")

Episodes = Iterator[tuple[str, dict[str, np.ndarray]]]


@dataclass(frozen=True)
class RawSource:
    """A source's fields, declared column names and rate, and how to read its episodes."""

    path: Path
    layout: str
    fields: Mapping[str, tuple[int, ...]]
    read: Callable[[], Episodes]
    names: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    fps: float | None = None
    num_episodes: int | None = None


def detect_layout(path: Path) -> str:
    """The layout of ``path`` (a :class:`ConfigError` naming what was looked for)."""
    if path.is_dir():
        if (path / "meta" / "info.json").is_file():
            return "lerobot"
        if find_builder_dir(path) is not None:
            return "rlds"
        if any(p.suffix.lower() in (".h5", ".hdf5", ".npz") for p in path.iterdir()):
            return "recordings"
    elif path.suffix.lower() in (".h5", ".hdf5", ".npz"):
        return "recordings"
    raise ConfigError(
        f"SOURCE: {path} is not a dataset the audit reads (expected a TFDS builder directory "
        "with dataset_info.json, a LeRobot v3 directory with meta/info.json, or HDF5/NPZ "
        "recordings)"
    )


def find_builder_dir(path: Path, depth: int = 3) -> Path | None:
    """The directory holding ``dataset_info.json`` at or below ``path`` (the newest version)."""
    if (path / "dataset_info.json").is_file() and (path / "features.json").is_file():
        return path
    if depth == 0 or not path.is_dir():
        return None
    found = [
        d
        for child in sorted(path.iterdir(), key=lambda p: _version_key(p.name))
        if child.is_dir() and (d := find_builder_dir(child, depth - 1)) is not None
    ]
    return found[-1] if found else None


def _version_key(name: str) -> tuple[int, ...] | tuple[str]:
    parts = name.split(".")
    return tuple(int(p) for p in parts) if all(p.isdigit() for p in parts) else (name,)


def open_source(path: str | os.PathLike[str], layout: str | None = None) -> RawSource:
    """Open ``path`` in ``layout`` (detected when None)."""
    root = Path(path)
    if not root.exists():
        raise ConfigError(f"SOURCE: {root} not found")
    kind = layout or detect_layout(root)
    if kind not in LAYOUTS:
        raise ConfigError(f"--layout: expected one of {', '.join(LAYOUTS)}, found {kind!r}")
    if kind == "rlds":
        from xembody.interchange.audit.sources.rlds import open_rlds

        return open_rlds(root)
    if kind == "lerobot":
        from xembody.interchange.audit.sources.lerobot import open_lerobot

        return open_lerobot(root)
    from xembody.interchange.audit.sources.recordings import open_recordings

    return open_recordings(root)


def numeric(where: str, name: str, value: object) -> np.ndarray | None:
    """``value`` as a float64 array of one row per step, or None for text and images."""
    array = np.asarray(value)
    if array.dtype.kind in "OSUb" or (array.dtype == np.uint8 and array.ndim >= 3):
        return None
    if array.dtype.kind not in "fiu":
        return None
    out = array.astype(np.float64)
    if out.ndim == 1:
        return out[:, None] if out.shape[0] else out.reshape(0, 1)
    if out.ndim == 2:
        return out
    raise DatasetError(
        f"{where}, field {name!r}: expected one vector per step, found {array.shape}"
    )


__all__ = ["LAYOUTS", "Episodes", "RawSource", "detect_layout", "find_builder_dir", "open_source"]
