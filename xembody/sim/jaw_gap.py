"""The physical gap of a URDF's own gripper, measured in its MuJoCo model.

The state's ``gripper_width`` is the physical gap between the fingers (docs/conventions.md,
"Gripper"). For a URDF's own gripper the registry maps the gripper joints onto a gap curve
measured here, instead of trusting a number typed at registration: a jaw that swings open is no
prismatic finger, its gap is not linear in its angle.

:func:`measure_jaw_gap` poses the gripper model (:func:`xembody.sim.urdf_mjcf.compile_arm`'s
``gripper_xml``) at :data:`SAMPLES` joint positions from closed to open. At each, rays from the
fixed jaw's face along the closing axis (the TCP's y axis, signed from the fixed jaw towards the
moving one) find the moving jaw's face, on :data:`LINES` lines across a band of +-:data:`BAND`
along the approach axis centred on the TCP: the narrowest is the widest object of that height the
TCP can hold there (the gap of parallel fingers everywhere; at the tips of a jaw that swings open
the gap is wider than the object it stalls on). Rays hit only the gripper's geoms (MuJoCo's ``mj_ray``, the
gripper's geoms in a geom group of their own), each convex piece as MuJoCo collides it. The
measured gaps, interpolated between the samples, are the gripper's gap curve (the registry's
``gripper.gap_curve``, its ends the width range): where the jaws no longer face each other
across the TCP (a jaw swung open past it) the curve continues along the
line through the :data:`EDGE` nearest measured samples, and it never narrows as the jaws open.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from xembody.errors import ConfigError

__all__ = ["BAND", "LINES", "SAMPLES", "JawGap", "measure_jaw_gap", "ray_clearance", "ray_gap"]

#: Joint positions sampled from closed to open.
SAMPLES = 21
#: Half the band (m) along the approach axis, centred on the TCP, over which the gap is the
#: narrowest: the sides of the 40-44 mm cubes the tasks grasp, held 5 mm above their centre.
BAND = 0.015
#: Lines across the band, each a ray from the fixed jaw's face along the closing axis.
LINES = 7
#: Samples at each end of the measured ones whose line continues the curve past them.
EDGE = 5
#: Samples further than this (m) off the line fitted to all of them are left out of the curve.
OUTLIER = 0.003
#: How far behind the fixed jaw's face (m) each ray starts.
SETBACK = 0.002
#: Geom groups the fixed and the moving jaw's geoms are put in, so a ray sees one jaw only.
_FIXED, _MOVING = 4, 5


@dataclass(frozen=True)
class JawGap:
    """The measured gap of a gripper: ``qpos`` (of the first joint) and ``gap`` (m) where the
    jaws face each other across the TCP; ``curve``: the gap at the :data:`SAMPLES` positions from
    closed to open (module docstring); ``width_closed`` / ``width_open``: its ends; ``residual``:
    how far (m) the measured gaps lie from a straight line in the joint, at most."""

    qpos: tuple[float, ...]
    gap: tuple[float, ...]
    width_closed: float
    width_open: float
    residual: float
    curve: tuple[float, ...] = ()


def ray_gap(
    model: object,
    data: object,
    tcp: np.ndarray,
    closing: np.ndarray,
    approach: np.ndarray,
    fixed_group: int,
    moving_group: int,
) -> float:
    """The gap (m) between two jaws of a posed MuJoCo ``model``: on :data:`LINES` lines across
    +-:data:`BAND` along ``approach`` through ``tcp``, a ray from the TCP back along ``closing``
    finds the face of the jaw whose geoms are in ``fixed_group``, and one from just behind that
    face forward the face of the jaw in ``moving_group`` (the other geoms are not seen); the
    narrowest of the lines, ``nan`` where no line crosses both."""
    import mujoco

    geomid = np.zeros(1, np.int32)

    def ray(start: np.ndarray, direction: np.ndarray, group: int) -> float:
        mask = np.zeros(6, np.uint8)
        mask[group] = 1
        dist = mujoco.mj_ray(model, data, start, direction, mask, 1, -1, geomid)
        return float(dist) if dist >= 0 else float("nan")

    across = []
    for off in np.linspace(-BAND, BAND, LINES):
        start = np.asarray(tcp) + off * np.asarray(approach)
        back = ray(start, -closing, fixed_group)  # -> the fixed face
        if np.isfinite(back):  # fixed face -> moving face, along the closing axis; from just
            # behind the face, so touching jaws (the ray would start inside) read 0
            behind = start - (back + SETBACK) * closing
            across.append(ray(behind, closing, moving_group) - SETBACK)
    if not np.isfinite(across).any():
        return float("nan")
    return max(0.0, float(np.nanmin(across)))


def ray_clearance(
    model: object,
    data: object,
    tcp: np.ndarray,
    direction: np.ndarray,
    approach: np.ndarray,
    group: int,
) -> float:
    """How far (m) the face of the jaw in ``group`` lies from ``tcp`` along ``direction``: the
    nearest over :data:`LINES` lines across +-:data:`BAND` along ``approach`` (``nan``: no line
    meets it)."""
    import mujoco

    geomid = np.zeros(1, np.int32)
    mask = np.zeros(6, np.uint8)
    mask[group] = 1
    found = []
    for off in np.linspace(-BAND, BAND, LINES):
        start = np.asarray(tcp) + off * np.asarray(approach)
        dist = mujoco.mj_ray(model, data, start, np.asarray(direction), mask, 1, -1, geomid)
        if dist >= 0:
            found.append(float(dist))
    return min(found) if found else float("nan")


def measure_jaw_gap(
    gripper_xml: str, joints: Sequence[str], qpos: Sequence[tuple[float, float]]
) -> JawGap:
    """The gap between the jaws of ``gripper_xml`` as its ``joints`` move together from closed to
    open (``qpos``: each joint's ``(closed, open)``; the first joint's positions are the samples):
    the geoms the first joint moves, and the rest (the fixed jaw, or the other fingers, which move
    with it; module docstring)."""
    import mujoco

    joint = joints[0]
    qpos_closed, qpos_open = qpos[0]
    root = ET.fromstring(gripper_xml)
    body = next(
        b for b in root.iter("body") if any(j.get("name") == joint for j in b.findall("joint"))
    )
    moving = {str(g.get("name")) for g in body.iter("geom")}
    fixed = {str(g.get("name")) for g in root.iter("geom")} - moving
    for geom in root.iter("geom"):
        geom.set("group", str(_MOVING if geom.get("name") in moving else _FIXED))
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    data = mujoco.MjData(model)
    ids = {n: model.geom(n).id for n in fixed | moving}
    site = model.site("grip_site").id
    # every joint at the same fraction of its closed -> open travel
    poses = [
        (int(model.jnt_qposadr[model.joint(n).id]), float(c), float(o))
        for n, (c, o) in zip(joints, qpos, strict=True)
    ]
    qs = np.linspace(qpos_closed, qpos_open, SAMPLES)
    gaps = np.full(SAMPLES, np.nan)
    for k, q in enumerate(qs):
        t = (q - qpos_closed) / (qpos_open - qpos_closed)
        for adr, a, b in poses:
            data.qpos[adr] = a + t * (b - a)
        mujoco.mj_kinematics(model, data)
        R = data.site_xmat[site].reshape(3, 3)
        towards = np.mean([data.geom_xpos[ids[n]] for n in moving], axis=0) - np.mean(
            [data.geom_xpos[ids[n]] for n in fixed], axis=0
        )
        c = R[:, 1] if towards @ R[:, 1] >= 0 else -R[:, 1]
        gaps[k] = ray_gap(model, data, data.site_xpos[site], c, R[:, 2], _FIXED, _MOVING)
    found = np.isfinite(gaps)
    if found.sum() < 3:
        raise ConfigError(
            f"gripper joint {joint!r}: the jaws face each other across the TCP at "
            f"{int(found.sum())} of {SAMPLES} positions from {qpos_closed:g} to {qpos_open:g}; "
            "the gap cannot be measured there (is --tcp-offset between the jaws?)"
        )
    from scipy.stats import theilslopes

    # Theil-Sen: a sample far off the line (jaw meshes that overlap when closed, a ray starting
    # inside one) does not tilt it, and is left out
    fit = theilslopes(gaps[found], qs[found], method="joint")
    off = np.abs(fit.slope * qs + fit.intercept - gaps)
    found &= off <= OUTLIER
    q, g = qs[found], gaps[found]
    residual = float(off[found].max())
    # the curve: the measured gaps, in between interpolated; past the last (first) position where
    # the jaws face each other across the TCP (a jaw that swings open passes it) continued along
    # the line through the nearest EDGE samples
    at = np.arange(SAMPLES)
    curve = np.interp(at, at[found], g)
    measured = at[found]
    for edge, outside in (
        (measured[-EDGE:], at > measured[-1]),
        (measured[:EDGE], at < measured[0]),
    ):
        if outside.any():
            line = theilslopes(gaps[edge], edge, method="joint")
            curve[outside] = line.intercept + line.slope * at[outside]
    curve = np.maximum.accumulate(np.maximum(curve, 0.0))  # no narrower as the jaws open
    return JawGap(
        qpos=tuple(float(v) for v in q),
        gap=tuple(float(v) for v in g),
        width_closed=float(curve[0]),
        width_open=float(curve[-1]),
        residual=residual,
        curve=tuple(float(v) for v in curve),
    )
