"""``xdemo`` for Octo and OpenVLA: the dataset config, the ``standardize_fn``, ``unscale_action``.

Written against Octo's ``octo/data/dataset.py`` (``make_dataset_from_rlds``), ``octo/data/oxe``
(``OXE_DATASET_CONFIGS``, ``make_oxe_dataset_kwargs``) and OpenVLA's fork
``prismatic/vla/datasets/rlds`` (``dataset.py``, ``oxe/configs.py``, ``oxe/materialize.py``); the
recipe is in docs/consumers.md. Nothing here imports Octo, OpenVLA or dlimp; the standardize
functions import TensorFlow only when called.

- :data:`OXE_DATASET_CONFIG` (Octo) and :data:`OPENVLA_OXE_DATASET_CONFIG`: ``OXE_DATASET_CONFIGS``
  entries with exactly the keys each one's ``make_oxe_dataset_kwargs`` expects (it passes any
  other key on to ``make_dataset_from_rlds``, which rejects it). Octo: ``image_obs_keys``,
  ``depth_obs_keys``, ``proprio_encoding`` = 2 (``POS_QUAT``: xyz + quaternion + gripper) and
  ``action_encoding`` = 1 (``EEF_POS``: delta xyz + delta roll/pitch/yaw + gripper opening, 1 =
  open); OpenVLA: ``state_obs_keys`` and ``state_encoding`` instead of ``proprio_encoding``. The
  encodings are plain ints: Octo and OpenVLA compare with ``is`` against their own ``IntEnum``
  members, so wrap them (``ActionEncoding(cfg["action_encoding"])``) when adding the entry to
  their registry. :func:`oxe_dataset_config` gives the entry for a list of cameras,
  :func:`oxe_registry_entry` the one for a built config (camera keys ``None`` where the build has
  no such camera: Octo's padding). :data:`ACTION_SCALE` are the fixed bounds of the stored action
  (also the build's metadata ``action_bounds.scale``).
- :func:`octo_dataset_kwargs` / :func:`openvla_dataset_kwargs`: the keyword arguments of their
  ``make_dataset_from_rlds`` (statistics from the build's ``dataset_statistics.json``, train split;
  OpenVLA's with ``action_proprio_normalization_type`` BOUNDS_Q99 and its one camera, ``primary``).
- :func:`standardize` (Octo: ``standardize_fn`` as the ModuleSpec :data:`OCTO_STANDARDIZE_SPEC`;
  OpenVLA: the function itself) casts the action and state to float32 and adds
  ``observation/proprio`` (= ``observation/state``).
- :func:`unscale_action`: a policy's action in xdemo units (after the consumer's own
  un-normalization) -> metres / radians per control step and the gripper opening.
"""

from __future__ import annotations

import copy
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from xembody.errors import ConfigError, DatasetError

#: The stored action's divisor per dimension: 0.05 m, 0.5 rad, gripper 1 (``ActionScaler``).
ACTION_SCALE: tuple[float, ...] = (0.05, 0.05, 0.05, 0.5, 0.5, 0.5, 1.0)
#: Octo/OpenVLA ``ProprioEncoding.POS_QUAT`` / ``StateEncoding.POS_QUAT``.
POS_QUAT = 2
#: Octo/OpenVLA ``ActionEncoding.EEF_POS``.
EEF_POS = 1
#: Normalize dx..dyaw, not the absolute gripper opening (both consumers' EEF_POS convention).
ACTION_NORMALIZATION_MASK: list[bool] = [True] * 6 + [False]
ABSOLUTE_ACTION_MASK: list[bool] = [False] * 6 + [True]
LANGUAGE_KEY = "language_instruction"

#: Octo's ``OXE_DATASET_CONFIGS`` entry (its keys only; the encodings as ints, see above).
OXE_DATASET_CONFIG: dict[str, Any] = {
    "image_obs_keys": {"primary": "image", "secondary": None, "wrist": "wrist_image"},
    "depth_obs_keys": {"primary": None, "secondary": None, "wrist": None},
    "proprio_encoding": POS_QUAT,
    "action_encoding": EEF_POS,
}
#: OpenVLA's entry: ``state_obs_keys`` are concatenated into ``observation/proprio`` (8-D).
OPENVLA_OXE_DATASET_CONFIG: dict[str, Any] = {
    "image_obs_keys": {"primary": "image", "secondary": None, "wrist": "wrist_image"},
    "depth_obs_keys": {"primary": None, "secondary": None, "wrist": None},
    "state_obs_keys": ["state"],
    "state_encoding": POS_QUAT,
    "action_encoding": EEF_POS,
}
#: OpenVLA's ``NormalizationType.BOUNDS_Q99`` (a ``str`` enum: the plain value compares equal):
#: [q01, q99] -> [-1, 1], clipped; what OpenVLA trains with (its default, NORMAL, gives
#: mean/std units that its ``ActionTokenizer`` clips to [-1, 1] without a word).
OPENVLA_NORMALIZATION = "bounds_q99"
#: Octo's default ``NormalizationType.NORMAL`` (mean 0, std 1; Octo has no BOUNDS_Q99).
OCTO_NORMALIZATION = "normal"
#: What the stored action is, beside the entry: the rotation encoding and its frame.
ACTION_ROTATION = "extrinsic xyz euler of R[t+1] R[t]^T, canonical base frame"

#: Octo's ``standardize_fn`` (a ``ModuleSpec``: Octo instantiates it by import path).
OCTO_STANDARDIZE_SPEC: dict[str, Any] = {
    "module": "xembody.rlds.oxe",
    "name": "standardize",
    "args": (),
    "kwargs": {},
}


def oxe_dataset_config(
    cameras: Sequence[str] = ("image", "wrist_image"), consumer: str = "octo"
) -> dict[str, Any]:
    """The ``OXE_DATASET_CONFIGS`` entry of ``consumer`` (``octo`` or ``openvla``) for a build with
    ``cameras`` (its features' camera keys).

    A camera the build lacks is ``None``: Octo and OpenVLA then insert an empty-string padding
    image that their pad mask marks as padding (never a black frame).
    """
    entries = {"octo": OXE_DATASET_CONFIG, "openvla": OPENVLA_OXE_DATASET_CONFIG}
    if consumer not in entries:
        raise ConfigError(f"consumer: expected octo or openvla, found {consumer!r}")
    unknown = [c for c in cameras if c not in ("image", "wrist_image")]
    if unknown:
        raise ConfigError(f"cameras: expected image and/or wrist_image, found {unknown}")
    config = copy.deepcopy(entries[consumer])
    config["image_obs_keys"] = {
        "primary": "image" if "image" in cameras else None,
        "secondary": None,
        "wrist": "wrist_image" if "wrist_image" in cameras else None,
    }
    return config


def oxe_registry_entry(
    config: str, data_dir: str | os.PathLike[str], consumer: str = "octo"
) -> dict[str, Any]:
    """The ``OXE_DATASET_CONFIGS`` entry of ``consumer`` for the built ``xdemo/<config>`` in
    ``data_dir``: :func:`oxe_dataset_config` with the build's cameras (its ``metadata.json``)."""
    return oxe_dataset_config(build_cameras(_version_dir(config, data_dir)), consumer)


def build_cameras(version_dir: str | os.PathLike[str]) -> tuple[str, ...]:
    """The camera features of a built version directory (from its ``metadata.json``)."""
    import json

    path = Path(version_dir) / "metadata.json"
    try:
        metadata = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read the build's metadata ({exc.strerror})") from None
    cameras = metadata.get("cameras")
    if not isinstance(cameras, list):
        raise DatasetError(f"{path}: field 'cameras' missing (a build older than xdemo 2.0.0?)")
    return tuple(str(c) for c in cameras)


def _common_kwargs(
    config: str, data_dir: str | os.PathLike[str], version_dir: Path
) -> dict[str, Any]:
    statistics = version_dir / "dataset_statistics.json"
    if not statistics.exists():
        raise DatasetError(f"{statistics}: missing; build xdemo/{config} first (xembody build)")
    entry = oxe_dataset_config(build_cameras(version_dir))
    return {
        "name": f"xdemo/{config}",
        "data_dir": str(Path(data_dir).expanduser()),
        "image_obs_keys": entry["image_obs_keys"],
        "language_key": LANGUAGE_KEY,
        "dataset_statistics": str(statistics),
    }


def dataset_statistics_path(config: str, data_dir: str | os.PathLike[str]) -> str:
    """The build's ``dataset_statistics.json`` of ``xdemo/<config>`` (what Octo's and OpenVLA's
    ``make_dataset_from_rlds(dataset_statistics=...)`` take)."""
    path = _version_dir(config, data_dir) / "dataset_statistics.json"
    if not path.exists():
        raise DatasetError(f"{path}: missing; build xdemo/{config} first (xembody build)")
    return str(path)


def _version_dir(config: str, data_dir: str | os.PathLike[str]) -> Path:
    from xembody.rlds.version import XDEMO_VERSION

    return Path(data_dir).expanduser() / "xdemo" / config / XDEMO_VERSION


def octo_dataset_kwargs(config: str, data_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """Keyword arguments of Octo's ``make_dataset_from_rlds`` for ``xdemo/<config>``.

    Add ``train=...`` (and any of Octo's own options) when calling it.
    """
    kwargs = _common_kwargs(config, data_dir, _version_dir(config, data_dir))
    kwargs.update(
        {
            "standardize_fn": dict(OCTO_STANDARDIZE_SPEC),
            "proprio_obs_key": "proprio",
            "action_normalization_mask": list(ACTION_NORMALIZATION_MASK),
        }
    )
    return kwargs


def openvla_dataset_kwargs(config: str, data_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """Keyword arguments of OpenVLA's ``make_dataset_from_rlds`` for ``xdemo/<config>``.

    One camera, ``primary`` (OpenVLA's models read one view; ``None`` in a camera-less build:
    OpenVLA's padding), and ``action_proprio_normalization_type`` :data:`OPENVLA_NORMALIZATION`.
    """
    kwargs = _common_kwargs(config, data_dir, _version_dir(config, data_dir))
    kwargs.update(
        {
            "image_obs_keys": {"primary": kwargs["image_obs_keys"]["primary"]},
            "standardize_fn": standardize,
            "state_obs_keys": ["state"],
            "absolute_action_mask": list(ABSOLUTE_ACTION_MASK),
            "action_normalization_mask": list(ACTION_NORMALIZATION_MASK),
            "action_proprio_normalization_type": OPENVLA_NORMALIZATION,
        }
    )
    return kwargs


def standardize(trajectory: dict[str, Any]) -> dict[str, Any]:
    """Octo's / OpenVLA's ``standardize_fn`` for xdemo (a trajectory as dlimp yields it).

    ``action`` and ``observation/state`` as float32 and ``observation/proprio = state``
    (8-D ``POS_QUAT``). Everything else is left as it is: the gripper is already an opening in
    [0, 1] with 1 = open (OXE's convention), images are PNG bytes for the consumer to decode.
    Every step's action is the motion executed from its observation, the last one's too.
    """
    import tensorflow as tf

    out = dict(trajectory)
    observation = dict(out["observation"])
    observation["state"] = tf.cast(observation["state"], tf.float32)
    observation["proprio"] = observation["state"]
    out["observation"] = observation
    out["action"] = tf.cast(out["action"], tf.float32)
    return out


def unscale_action(
    action: Any, scale: Sequence[float] | None = None, *, clip: bool = True
) -> np.ndarray:
    """A stored-units action ``(..., 7)`` -> ``[dx, dy, dz]`` m, ``[droll, dpitch, dyaw]`` rad
    per control step and the gripper opening (1 = open), float64.

    ``action``: what the policy predicts after the consumer's un-normalization (Octo's
    ``unnormalization_statistics``, OpenVLA's ``unnorm_key``), i.e. in the dataset's units.
    ``scale``: the divisors (default :data:`ACTION_SCALE`; a build's own are in its metadata,
    ``action_bounds.scale``, see :func:`scale_from_metadata`). ``clip``: first clip motion to
    [-1, 1] and the gripper to [0, 1], the stored range. The xembody environments take the
    stored-units action directly; this is for a robot driven in metres and radians.
    """
    a = np.asarray(action, dtype=np.float64)
    if a.shape[-1:] != (7,):
        raise ConfigError(f"action: expected shape (..., 7), found {a.shape}")
    s = np.asarray(ACTION_SCALE if scale is None else scale, dtype=np.float64)
    if s.shape != (7,) or not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise ConfigError(f"scale: expected 7 positive numbers, found {s.tolist()}")
    if not np.all(np.isfinite(a)):
        raise DatasetError("action: NaN or inf in the policy's output")
    if clip:
        a = a.copy()
        a[..., :6] = np.clip(a[..., :6], -1.0, 1.0)
        a[..., 6] = np.clip(a[..., 6], 0.0, 1.0)
    return a * s


def scale_from_metadata(metadata: Mapping[str, Any]) -> tuple[float, ...]:
    """``action_bounds.scale`` of a build's metadata (``tfds.builder(...).info.metadata``)."""
    try:
        scale = tuple(float(v) for v in metadata["action_bounds"]["scale"])
    except (KeyError, TypeError, ValueError):
        raise DatasetError("metadata: field 'action_bounds.scale' missing or not numbers") from None
    if len(scale) != 7:
        raise DatasetError(f"metadata: action_bounds.scale has {len(scale)} numbers, expected 7")
    return scale


__all__ = [
    "ABSOLUTE_ACTION_MASK",
    "ACTION_NORMALIZATION_MASK",
    "ACTION_ROTATION",
    "ACTION_SCALE",
    "EEF_POS",
    "OCTO_NORMALIZATION",
    "OCTO_STANDARDIZE_SPEC",
    "OPENVLA_NORMALIZATION",
    "OPENVLA_OXE_DATASET_CONFIG",
    "OXE_DATASET_CONFIG",
    "POS_QUAT",
    "build_cameras",
    "dataset_statistics_path",
    "octo_dataset_kwargs",
    "openvla_dataset_kwargs",
    "oxe_dataset_config",
    "oxe_registry_entry",
    "scale_from_metadata",
    "standardize",
    "unscale_action",
]
