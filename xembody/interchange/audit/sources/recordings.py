"""The recordings ``xembody ingest`` reads: robomimic HDF5, the plain HDF5 layout, NPZ.

- robomimic (a ``data`` group of ``demo_<N>`` groups): each demo's datasets, named by their path
  inside the demo (``obs/robot0_eef_pos``, ``actions``); the rate from ``env_args``
  (``env_kwargs.control_freq``).
- plain HDF5: one top-level group per episode (natural order), its datasets by path; a ``fps``
  attribute or dataset gives the rate.
- NPZ: one file per episode, its arrays by key.

A directory reads every ``*.h5``/``*.hdf5``/``*.npz`` in it, sorted. Images (uint8 arrays of
three or more dimensions) and text are skipped.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from xembody.errors import ConfigError, DatasetError, RecordingError
from xembody.interchange.audit.sources import Episodes, RawSource, numeric
from xembody.interchange.ingest.plain import natural_key
from xembody.interchange.ingest.robomimic import control_freq


def _files(root: Path) -> list[Path]:
    if root.is_file():
        return [root]
    files = sorted(p for p in root.iterdir() if p.suffix.lower() in (".h5", ".hdf5", ".npz"))
    if not files:
        raise ConfigError(f"SOURCE: no .h5/.hdf5/.npz files in {root}")
    return files


def _datasets(group: Any, prefix: str = "") -> dict[str, Any]:
    import h5py

    out: dict[str, Any] = {}
    for name, item in group.items():
        if isinstance(item, h5py.Group):
            out.update(_datasets(item, f"{prefix}{name}/"))
        elif isinstance(item, h5py.Dataset):
            out[f"{prefix}{name}"] = item
    return out


def _read_hdf5(path: Path) -> Episodes:
    import h5py

    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise RecordingError(f"{path}: cannot open as HDF5 ({exc})") from None
    with f:
        if "data" in f and isinstance(f["data"], h5py.Group):
            data = f["data"]
            groups = sorted((n for n in data if n.startswith("demo_")), key=natural_key)
            parent, prefix = data, "data/"
        else:
            groups = sorted((n for n in f if isinstance(f[n], h5py.Group)), key=natural_key)
            parent, prefix = f, ""
        if not groups:
            raise RecordingError(f"{path}: no episode groups")
        for name in groups:
            where = f"{path}, {prefix}{name}"
            arrays: dict[str, np.ndarray] = {}
            for key, ds in _datasets(parent[name]).items():
                if ds.ndim == 0 or (ds.dtype == np.uint8 and ds.ndim >= 3):
                    continue
                value = numeric(where, key, ds[()])
                if value is not None:
                    arrays[key] = value
            yield where, arrays


def _fps(path: Path) -> float | None:
    if path.suffix.lower() == ".npz":
        with np.load(path, allow_pickle=False) as archive:
            return float(archive["fps"]) if "fps" in archive.files else None
    import h5py

    with h5py.File(path, "r") as f:
        if "data" in f:
            hz = control_freq(f["data"])
            if hz is not None:
                return hz
        for holder in (f, *(f[n] for n in list(f)[:1] if isinstance(f[n], h5py.Group))):
            if "fps" in holder.attrs:
                return float(holder.attrs["fps"])
            if isinstance(holder, h5py.Group) and "fps" in holder:
                return float(holder["fps"][()])
    return None


def _read_npz(path: Path) -> Episodes:
    try:
        archive = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise RecordingError(f"{path}: cannot open as NPZ ({exc})") from None
    with archive:
        arrays = {}
        for key in archive.files:
            value = archive[key]
            if value.ndim == 0 or (value.dtype == np.uint8 and value.ndim >= 3):
                continue
            array = numeric(str(path), key, value)
            if array is not None:
                arrays[key] = array
    yield str(path), arrays


def open_recordings(root: Path) -> RawSource:
    """The :class:`RawSource` of a recordings file or directory (fields from its first episode)."""
    files = _files(root)

    def read() -> Episodes:
        for path in files:
            yield from (_read_npz(path) if path.suffix.lower() == ".npz" else _read_hdf5(path))

    first = next(read(), None)
    if first is None:
        raise DatasetError(f"{root}: no episodes")
    fields = {k: tuple(v.shape[1:]) for k, v in first[1].items()}
    return RawSource(root, "recordings", fields, read, fps=_fps(files[0]))


__all__ = ["open_recordings"]
