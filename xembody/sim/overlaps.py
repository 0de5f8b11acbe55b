"""Geometry that overlaps at every joint configuration: an artefact of the model, not a collision.

A registered URDF arm (backend ``mujoco_urdf``) is assembled from parts that were not made for
each other: robosuite's mount and grippers, and link meshes that MuJoCo collides as their convex
hulls. Where two bodies of the assembled robot penetrate at *every* joint configuration (z1's
``link04`` hull and an attached PandaGripper's hand, in every one of :data:`SAMPLES` random
poses), the contact is no self-collision the arm could avoid: it is a constant brake on the joints
between the two (z1's roll follows only part of the common action). Such a pair cannot separate,
so it is
excluded as MuJoCo excludes a parent and its child (:func:`persistent_overlaps`), and every other
contact stays.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Overlap", "persistent_overlaps"]

#: Random joint configurations sampled (within the joint ranges; the first is the model's own).
SAMPLES = 100


@dataclass(frozen=True)
class Overlap:
    """Two bodies in contact at every sampled configuration; ``depth`` (m): the shallowest."""

    body1: str
    body2: str
    depth: float

    def __str__(self) -> str:
        return f"{self.body1} / {self.body2} ({self.depth * 1e3:.1f} mm deep at every pose)"


def persistent_overlaps(
    model: Any, *, samples: int = SAMPLES, seed: int = 0
) -> tuple[Overlap, ...]:
    """The body pairs of MuJoCo ``model`` that penetrate at all of ``samples`` configurations.

    The first configuration is ``model``'s ``qpos0``; the others draw every limited hinge or slide
    joint uniformly over its range (unlimited ones over +-pi). Contacts MuJoCo already filters
    (parent and child, welded bodies) never count.
    """
    import mujoco

    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    movable = [
        j
        for j in range(model.njnt)
        if model.jnt_type[j] in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
    ]
    adr = np.array([model.jnt_qposadr[j] for j in movable], dtype=int)
    lo = np.array([model.jnt_range[j, 0] if model.jnt_limited[j] else -np.pi for j in movable])
    hi = np.array([model.jnt_range[j, 1] if model.jnt_limited[j] else np.pi for j in movable])
    common: dict[tuple[int, int], float] | None = None
    for k in range(samples):
        data.qpos[:] = model.qpos0
        if k and len(adr):
            data.qpos[adr] = rng.uniform(lo, hi)
        mujoco.mj_forward(model, data)
        depth: dict[tuple[int, int], float] = {}
        for c in data.contact[: data.ncon]:
            if c.dist >= 0:
                continue
            b1, b2 = sorted((int(model.geom_bodyid[c.geom1]), int(model.geom_bodyid[c.geom2])))
            depth[(b1, b2)] = max(depth.get((b1, b2), 0.0), -float(c.dist))
        if common is None:
            common = depth
        else:
            common = {p: min(d, depth[p]) for p, d in common.items() if p in depth}
        if not common:
            return ()
    return tuple(
        Overlap(model.body(b1).name, model.body(b2).name, d)
        for (b1, b2), d in sorted((common or {}).items())
    )
