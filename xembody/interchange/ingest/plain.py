"""Readers for xembody's plain interchange layout, in HDF5 or NPZ.

One episode holds these arrays (only ``joint_positions`` is required)::

    joint_positions   (T, n)  float   joint positions, rad (or m), columns named by joint_names
    joint_names       (n,)    str     names of those columns (else registry order, n = DoF)
    timestamps        (T,)    float   seconds, strictly increasing (else uniform at fps)
    fps               ()      float   sample rate when there are no timestamps (else --fps)
    joint_velocities  (T, n)  float   same columns as joint_positions
    gripper_qpos      (T, G)  float   native gripper joint positions, or instead
    gripper_width     (T,)    float   finger gap in metres (0 = closed)
    gripper_command   (T,)    float   commanded opening in [0, 1], 1 = open
    actions           (T, A)  float   the robot's own commands (kept as raw_action)
    reward            (T,)    float
    object_state      (T, K)  float
    images/<camera>   (T, H, W, 3) uint8, upright (row 0 = top); name wrist cameras *wrist*
    task, instruction ()      str     optional; --task / --instruction override
    success, terminated ()    bool    optional

**HDF5**: one file holds one episode per top-level group (any names, read in natural order:
``episode_2`` before ``episode_10``); scalars (``fps``, ``task``, ``instruction``, ``success``,
``terminated``) and ``joint_names`` may also be attributes of the group or of the file (the
group wins). **NPZ**: one file = one episode, the keys above (``images/<camera>`` keys as
written by ``np.savez(path, **{"images/agentview": frames})``). A directory input reads every
``*.h5``/``*.hdf5``/``*.npz`` in it, sorted.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from xembody.errors import RecordingError
from xembody.interchange.ingest.rejected import REJECTING_ERRORS, Rejected
from xembody.interchange.source import SourceEpisode

ARRAY_FIELDS: tuple[str, ...] = (
    "joint_positions",
    "timestamps",
    "joint_velocities",
    "gripper_qpos",
    "gripper_width",
    "gripper_command",
    "actions",
    "reward",
    "object_state",
)
SCALAR_FIELDS: tuple[str, ...] = ("fps", "task", "instruction", "success", "terminated")
KNOWN_FIELDS = frozenset((*ARRAY_FIELDS, *SCALAR_FIELDS, "joint_names", "images"))


def natural_key(name: str) -> tuple[Any, ...]:
    """Sort key that orders ``episode_2`` before ``episode_10``."""
    return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", name))


def _text(value: Any) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.ndarray) and value.shape == ():
        return _text(value.item())
    return str(value)


def _scalars(where: str, values: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in SCALAR_FIELDS:
        if key not in values:
            continue
        value = values[key]
        if key in ("task", "instruction"):
            out[key] = _text(value)
        elif key == "fps":
            try:
                out[key] = float(np.asarray(value))
            except (TypeError, ValueError):
                raise RecordingError(
                    f"{where}, field 'fps': expected a number, found {value!r}"
                ) from None
        else:
            out[key] = bool(np.asarray(value))
    return out


def _episode(where: str, arrays: Mapping[str, Any], scalars: Mapping[str, Any],
             names: Any, images: Mapping[str, np.ndarray]) -> SourceEpisode:  # fmt: skip
    if "joint_positions" not in arrays:
        raise RecordingError(
            f"{where}, field 'joint_positions': missing (found {sorted(arrays) or 'nothing'})"
        )
    fields = _scalars(where, scalars)
    return SourceEpisode(
        where=where,
        joint_names=None if names is None else tuple(_text(n) for n in np.asarray(names).ravel()),
        images=images,
        **{k: arrays[k] for k in ARRAY_FIELDS if k in arrays},
        **fields,
    )


def read_plain_hdf5(path: Path) -> Iterator[SourceEpisode | Rejected]:
    """Every episode group of one plain-layout HDF5 file (a :class:`Rejected` for a bad one)."""
    import h5py

    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise RecordingError(f"{path}: cannot open as HDF5 ({exc})") from None
    with f:
        groups = sorted((n for n in f if isinstance(f[n], h5py.Group)), key=natural_key)
        if not groups:
            raise RecordingError(f"{path}: no episode groups (expected one group per episode)")
        for name in groups:
            try:
                episode = _hdf5_episode(f, path, name)
            except REJECTING_ERRORS as exc:
                yield Rejected(path, name, exc)
                continue
            yield episode


def _hdf5_episode(f: Any, path: Path, name: str) -> SourceEpisode:
    group = f[name]
    where = f"{path}, {name}"
    unknown = sorted(set(group) - KNOWN_FIELDS)
    if unknown:
        raise RecordingError(
            f"{where}: unknown fields {unknown}; expected any of {sorted(KNOWN_FIELDS)}"
        )
    arrays = {k: group[k][()] for k in ARRAY_FIELDS if k in group}
    scalars: dict[str, Any] = {**dict(f.attrs), **dict(group.attrs)}
    scalars.update({k: group[k][()] for k in SCALAR_FIELDS if k in group})
    if "joint_names" in group:
        names = group["joint_names"][()]
    else:
        names = group.attrs.get("joint_names", f.attrs.get("joint_names"))
    images = {}
    if "images" in group:
        images = {cam: np.asarray(ds[()]) for cam, ds in group["images"].items()}
    return _episode(where, arrays, scalars, names, images)


def read_npz(path: Path) -> Iterator[SourceEpisode]:
    """The one episode of a plain-layout ``.npz`` file."""
    try:
        archive = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise RecordingError(f"{path}: cannot open as NPZ ({exc})") from None
    with archive:
        keys = set(archive.files)
        images = {k.split("/", 1)[1]: archive[k] for k in sorted(keys) if k.startswith("images/")}
        unknown = sorted(k for k in keys - KNOWN_FIELDS if not k.startswith("images/"))
        if unknown:
            raise RecordingError(
                f"{path}: unknown fields {unknown}; expected any of {sorted(KNOWN_FIELDS)} "
                "and images/<camera>"
            )
        arrays = {k: archive[k] for k in ARRAY_FIELDS if k in keys}
        scalars = {k: archive[k] for k in SCALAR_FIELDS if k in keys}
        names = archive["joint_names"] if "joint_names" in keys else None
        yield _episode(str(path), arrays, scalars, names, images)


__all__ = ["ARRAY_FIELDS", "SCALAR_FIELDS", "natural_key", "read_npz", "read_plain_hdf5"]
