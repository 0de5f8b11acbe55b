"""The physical finger gap of a linkage gripper by URDF forward kinematics of its joints.

A registry gripper with ``pads`` (docs/conventions.md, "Gripper") names, per finger, a URDF link
whose collision geometry is the pad's box and the gripper joints of the chain ``ee_link -> pad``.
The gap is the smallest distance between a left and a right pad box measured along the TCP's y
axis (the closing direction, from the left pads to the right ones), inner face to inner face,
clipped at 0 where pads touch or cross::

    gap = max(0, min_{l, r} (p_r - p_l) . y - h_l - h_r),   h = |R^T y| . half_size

with ``p``, ``R`` the pad box poses in the ee_link frame and ``y`` the TCP's y axis there.

The chains run through the same :class:`~xembody.robots.kinematics.Kinematics` as the arm (one
FK implementation), each as a small serial chain with its own joints. Checked against the
simulator's own pad boxes by ``tools/export_gripper_pads.py`` and tests/robots/test_pads.py.
"""

from __future__ import annotations

import dataclasses
import threading

import numpy as np

from xembody.errors import ConfigError, RecordingError
from xembody.robots.config import PadLink, RobotConfig
from xembody.robots.transforms import IDENTITY

_CACHE: dict[tuple[RobotConfig, str], tuple[object, np.ndarray]] = {}
_LOCK = threading.Lock()


def _box_half_size(config: RobotConfig, link: str) -> np.ndarray:
    """Half extents ``(3,)`` of the box collision geometry of URDF ``link``."""
    from xembody.robots.urdf_model import load_urdf

    robot = load_urdf(config.urdf_path).robot  # the one URDF model (yourdfpy's Robot)
    found = next((lk for lk in robot.links if lk.name == link), None)
    boxes = [] if found is None else [c.geometry.box for c in found.collisions if c.geometry.box]
    if len(boxes) != 1:
        raise ConfigError(
            f"robot {config.name!r}, field 'gripper.pads': link {link!r} in {config.urdf_path} "
            f"needs exactly one <collision><geometry><box>, found {len(boxes)}"
        )
    return 0.5 * np.asarray(boxes[0].size, dtype=np.float64)


def _chain(config: RobotConfig, pad: PadLink):  # type: ignore[no-untyped-def]
    """(:class:`Kinematics` of ``ee_link -> pad.link``, the pad box's half extents)."""
    from xembody.robots.kinematics import Kinematics

    key = (config, pad.link)
    with _LOCK:
        cached = _CACHE.get(key)
        if cached is None:
            sub = dataclasses.replace(
                config,
                base_link=config.ee_link,
                ee_link=pad.link,
                joint_names=pad.joints,
                joint_limits=tuple((-np.pi, np.pi) for _ in pad.joints),
                T_canonical_urdfbase=IDENTITY,
                T_ee_tcp=IDENTITY,
                action_mask=(True,) * 7,
            )
            cached = (Kinematics(sub), _box_half_size(config, pad.link))
            _CACHE[key] = cached
        return cached


def pad_gap(config: RobotConfig, gripper_qpos: np.ndarray) -> np.ndarray:
    """Finger gap in metres ``(...)`` from all gripper joints ``(..., G)`` (``joint_names`` order)."""
    g = config.gripper
    q = np.asarray(gripper_qpos, dtype=np.float64)
    if q.ndim == 0 or q.shape[-1] != len(g.joint_names):
        raise RecordingError(
            f"gripper_qpos: the pad gap of robot {config.name!r} needs every gripper joint "
            f"{list(g.joint_names)}, found shape {q.shape}"
        )
    flat = q.reshape(-1, q.shape[-1])
    y = np.asarray(config.T_ee_tcp.matrix)[:3, 1]  # closing axis in the ee_link frame
    # per pad: (centre along y (N,), half extent along y (N,))
    along: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {"left": [], "right": []}
    for pad in g.pads:
        cols = [g.joint_names.index(j) for j in pad.joints]
        kin, half = _chain(config, pad)
        T = np.asarray(kin.fk(flat[:, cols]))  # (N, 4, 4) pad box poses in ee_link
        extent = np.abs(np.einsum("nij,i->nj", T[:, :3, :3], y)) @ half
        along[pad.side].append((T[:, :3, 3] @ y, extent))
    gaps = [(cr - cl) - (hl + hr) for cl, hl in along["left"] for cr, hr in along["right"]]
    gap = np.maximum(np.min(np.stack(gaps), axis=0), 0.0)
    return gap.reshape(q.shape[:-1])


__all__ = ["pad_gap"]
