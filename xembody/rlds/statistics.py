"""The two statistics files of an ``xdemo`` build, both over the train split.

``dataset_statistics.json`` is in the layout Octo and OpenVLA read directly
(``make_dataset_from_rlds(dataset_statistics=<path>)``; Octo's
``octo/data/utils/data_utils.py`` and OpenVLA's ``prismatic/vla/datasets/rlds/utils/data_utils.py``
``get_dataset_statistics`` / ``normalize_action_and_proprio``)::

    {"action": F, "proprio": F, "num_transitions": n, "num_trajectories": m}

with ``F = {mean, std, max, min, q01, q99, p01, p99, mask}``: per-dimension float lists (``std``
is numpy's population ``std``, quantiles numpy's default ``linear`` method, exactly as those
consumers compute them; ``p01``/``p99`` are Octo's names, ``q01``/``q99`` OpenVLA's) and ``mask``
in *their* meaning: true for a dimension to normalize. Action: the six motion dimensions, not the
gripper (an absolute opening in [0, 1], which OXE leaves as it is). Proprio is
``observation/state`` (8-D), every dimension normalized. ``n`` counts every step (as Octo counts
them; every one an executed motion), ``m`` the train episodes.

``xembody_statistics.json`` holds xembody's richer statistics (per embodiment and pooled,
:class:`xembody.normalize.statistics.DatasetStatistics`); there the registry's commanded action
dimensions are ``commanded_mask`` (a name that cannot be mistaken for the consumers' ``mask``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from xembody._atomic import atomic_write_text
from xembody.errors import DatasetError

CONSUMER_FILE = "dataset_statistics.json"
XEMBODY_FILE = "xembody_statistics.json"
#: The fields of one consumer feature entry, in file order.
CONSUMER_FIELDS: tuple[str, ...] = ("mean", "std", "max", "min", "q01", "q99", "p01", "p99", "mask")
#: The top-level keys of the consumer file.
CONSUMER_KEYS: tuple[str, ...] = ("action", "proprio", "num_transitions", "num_trajectories")
#: Octo/OpenVLA ``mask`` for the action: normalize dx..dyaw, leave the gripper opening as it is.
ACTION_NORMALIZATION_MASK: tuple[bool, ...] = (True,) * 6 + (False,)
PROPRIO_NORMALIZATION_MASK: tuple[bool, ...] = (True,) * 8
#: The xembody file's name for the registry's commanded-dimension mask.
COMMANDED_MASK = "commanded_mask"


def _feature(values: np.ndarray, mask: tuple[bool, ...]) -> dict[str, Any]:
    x = np.asarray(values, dtype=np.float64)
    q01 = np.quantile(x, 0.01, axis=0).tolist()
    q99 = np.quantile(x, 0.99, axis=0).tolist()
    return {
        "mean": x.mean(0).tolist(),
        "std": x.std(0).tolist(),
        "max": x.max(0).tolist(),
        "min": x.min(0).tolist(),
        "q01": q01,
        "q99": q99,
        "p01": q01,
        "p99": q99,
        "mask": list(mask),
    }


def consumer_statistics(
    episodes: Iterable[tuple[np.ndarray, np.ndarray]],
) -> dict[str, Any]:
    """The consumer file's dict from ``(action  # (T, 7), state  # (T, 8))`` train episodes.

    The arrays are the stored float32 values; statistics are computed in float64.
    """
    actions, states = [], []
    for action, state in episodes:
        actions.append(np.asarray(action, dtype=np.float32))
        states.append(np.asarray(state, dtype=np.float32))
    if not actions:
        raise DatasetError(f"{CONSUMER_FILE}: no train episodes to compute statistics from")
    a, s = np.concatenate(actions), np.concatenate(states)
    return {
        "action": _feature(a, ACTION_NORMALIZATION_MASK),
        "proprio": _feature(s, PROPRIO_NORMALIZATION_MASK),
        "num_transitions": int(a.shape[0]),
        "num_trajectories": len(actions),
    }


def xembody_statistics_dict(statistics: Any) -> dict[str, Any]:
    """``DatasetStatistics.to_dict()`` with each action ``mask`` renamed :data:`COMMANDED_MASK`."""
    data = statistics.to_dict()
    entries = [*data.get("embodiments", {}).values(), data.get("all", {})]
    for entry in entries:
        action = entry.get("action", {})
        if "mask" in action:
            action[COMMANDED_MASK] = action.pop("mask")
    return dict(data)


def read_xembody_statistics(path: str | os.PathLike[str]) -> Any:
    """``xembody_statistics.json`` as :class:`xembody.normalize.statistics.DatasetStatistics`."""
    from xembody.normalize.statistics import DatasetStatistics, read_statistics_json

    data = read_statistics_json(path)
    return DatasetStatistics.from_dict(to_normalize_layout(data), where=str(path))


def to_normalize_layout(data: Any) -> Any:
    """A parsed ``xembody_statistics.json`` with ``commanded_mask`` named ``mask`` again."""
    if not isinstance(data, Mapping):
        return data
    out = json.loads(json.dumps(data))
    for entry in [*out.get("embodiments", {}).values(), out.get("all", {})]:
        action = entry.get("action", {}) if isinstance(entry, dict) else {}
        if isinstance(action, dict) and COMMANDED_MASK in action:
            action["mask"] = action.pop(COMMANDED_MASK)
    return out


def consumer_layout_problems(data: Any) -> list[str]:
    """What makes ``data`` differ from the consumer layout (empty: it is exactly that layout)."""
    if not isinstance(data, Mapping):
        return [f"expected a JSON object, found {type(data).__name__}"]
    problems = []
    if sorted(data) != sorted(CONSUMER_KEYS):
        problems.append(f"top-level keys {sorted(data)}, expected {sorted(CONSUMER_KEYS)}")
    for key, dim, mask in (
        ("action", 7, ACTION_NORMALIZATION_MASK),
        ("proprio", 8, PROPRIO_NORMALIZATION_MASK),
    ):
        entry = data.get(key)
        if not isinstance(entry, Mapping):
            problems.append(f"{key}: missing")
            continue
        if sorted(entry) != sorted(CONSUMER_FIELDS):
            problems.append(f"{key}: fields {sorted(entry)}, expected {sorted(CONSUMER_FIELDS)}")
        for field in CONSUMER_FIELDS[:-1]:
            values = entry.get(field)
            if not (
                isinstance(values, list)
                and len(values) == dim
                and all(isinstance(v, float | int) and not isinstance(v, bool) for v in values)
            ):
                problems.append(f"{key}.{field}: expected {dim} numbers, found {values!r}")
        if entry.get("mask") != list(mask):
            problems.append(f"{key}.mask: expected {list(mask)}, found {entry.get('mask')!r}")
    for key in ("num_transitions", "num_trajectories"):
        value = data.get(key)
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            problems.append(f"{key}: expected a positive integer, found {value!r}")
    return problems


def write_statistics(
    directory: str | os.PathLike[str], consumer: Mapping[str, Any], xembody: Any
) -> tuple[Path, Path]:
    """Write both files atomically into ``directory`` (mode 0644); returns their paths."""
    target = Path(directory)
    consumer_path, xembody_path = target / CONSUMER_FILE, target / XEMBODY_FILE
    atomic_write_text(consumer_path, json.dumps(consumer, indent=2, allow_nan=False) + "\n")
    text = json.dumps(xembody_statistics_dict(xembody), indent=2, allow_nan=False) + "\n"
    atomic_write_text(xembody_path, text)
    for path in (consumer_path, xembody_path):
        path.chmod(0o644)
    return consumer_path, xembody_path


__all__ = [
    "ACTION_NORMALIZATION_MASK",
    "COMMANDED_MASK",
    "CONSUMER_FIELDS",
    "CONSUMER_FILE",
    "CONSUMER_KEYS",
    "PROPRIO_NORMALIZATION_MASK",
    "XEMBODY_FILE",
    "consumer_layout_problems",
    "consumer_statistics",
    "read_xembody_statistics",
    "to_normalize_layout",
    "write_statistics",
    "xembody_statistics_dict",
]
