"""Input checks shared by the normalize modules: shapes, dtypes and finiteness.

Every problem raises a :class:`~xembody.errors.XEmbodyError` subclass that names the argument,
the expected shape and the shape (or bad value) found. Nothing here loops over time steps.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from xembody.errors import ConfigError, RecordingError, closest

ROTATION_ENCODINGS: tuple[str, ...] = ("rpy", "axis_angle")


def check_rotation(rotation: str) -> str:
    """Return ``rotation`` if it is a known rotation encoding, else raise :class:`ConfigError`."""
    if rotation not in ROTATION_ENCODINGS:
        raise ConfigError(
            f"rotation: expected one of {list(ROTATION_ENCODINGS)}, found {rotation!r}"
            f"{closest(str(rotation), ROTATION_ENCODINGS)}"
        )
    return rotation


def float_array(
    value: object,
    name: str,
    tail: Sequence[int | None],
    *,
    min_ndim: int | None = None,
) -> np.ndarray:
    """``value`` as a finite float64 array whose trailing dimensions are ``tail``.

    ``None`` in ``tail`` accepts any size. ``min_ndim`` (default ``len(tail)``) is the least number
    of dimensions; any extra leading dimensions are batch dimensions.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise RecordingError(
            f"{name}: expected a numeric array, found {type(value).__name__} ({exc})"
        ) from None
    need = len(tail) if min_ndim is None else min_ndim
    shape_txt = "(" + ", ".join(["...", *("N" if t is None else str(t) for t in tail)]) + ")"
    if arr.ndim < need or (
        tail
        and any(
            t is not None and s != t for s, t in zip(arr.shape[-len(tail) :], tail, strict=True)
        )
    ):
        raise RecordingError(f"{name}: expected shape {shape_txt}, found {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise RecordingError(
            f"{name}: expected finite numbers, found {arr[tuple(bad)]} at index {tuple(bad.tolist())}"
        )
    return arr


#: Largest accepted deviation of a pose's rotation from orthonormal (``|R R^T - I|``, max entry).
#: Catches transposed, scaled or garbled matrices; URDF FK through pytorch-kinematics already
#: shows ~1e-7 (rpy offsets near pi/2 lose float64 precision in its parser), so not tighter.
ORTHONORMAL_TOLERANCE = 1e-5


def check_poses(T: np.ndarray, name: str) -> np.ndarray:
    """``T  # (..., 4, 4)`` if every matrix is a rigid transform, else :class:`RecordingError`.

    Rotation blocks must be orthonormal to :data:`ORTHONORMAL_TOLERANCE` with determinant +1 and
    the last row ``[0, 0, 0, 1]``; the error names the first offending index.
    """
    if T.size == 0:
        return T
    R = T[..., :3, :3]
    rows = [R[..., i, :] for i in range(3)]
    # entries of R R^T - I from row dot products (elementwise: faster than batched matmul)
    dev = np.zeros(T.shape[:-2])
    for i in range(3):
        for k in range(i, 3):
            dot = rows[i][..., 0] * rows[k][..., 0] + rows[i][..., 1] * rows[k][..., 1]
            dot = dot + rows[i][..., 2] * rows[k][..., 2]
            dev = np.maximum(dev, np.abs(dot - 1.0) if i == k else np.abs(dot))
    bottom = np.maximum(np.abs(T[..., 3, :3]).max(axis=-1), np.abs(T[..., 3, 3] - 1.0))
    # determinant as the triple product r0 . (r1 x r2) of the rows
    r0, r1, r2 = rows
    det = (
        r0[..., 0] * (r1[..., 1] * r2[..., 2] - r1[..., 2] * r2[..., 1])
        + r0[..., 1] * (r1[..., 2] * r2[..., 0] - r1[..., 0] * r2[..., 2])
        + r0[..., 2] * (r1[..., 0] * r2[..., 1] - r1[..., 1] * r2[..., 0])
    )
    bad = (dev > ORTHONORMAL_TOLERANCE) | (bottom > ORTHONORMAL_TOLERANCE)
    if np.any(bad):
        at = tuple(np.argwhere(bad)[0].tolist())
        raise RecordingError(
            f"{name}: expected rigid transforms (orthonormal rotation, last row [0, 0, 0, 1]), "
            f"found |R R^T - I| = {dev[at]:.3g} and last-row error {bottom[at]:.3g} at index {at}"
        )
    if np.any(det < 0):
        at = tuple(np.argwhere(det < 0)[0].tolist())
        raise RecordingError(
            f"{name}: expected proper rotations (determinant +1), found a reflection at index {at}"
        )
    return T
