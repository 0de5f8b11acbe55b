"""The physical gap of a URDF's own gripper, measured in its MuJoCo model.

The state's ``gripper_width`` is the physical gap between the fingers (docs/conventions.md,
"Gripper"). For a URDF's own gripper the registry maps the first gripper joint linearly onto a
width range; this module measures that range instead of trusting a number typed at registration
(a jaw that swings open is no prismatic finger: z1's, guessed as 0-100 mm over 0-1 rad, read
48-50 mm on the 41-43 mm Lift cube, where Panda reads 39 mm).

:func:`measure_jaw_gap` poses the gripper model (:func:`xembody.sim.urdf_mjcf.compile_arm`'s
``gripper_xml``) at :data:`SAMPLES` joint positions from closed to open. At each, rays from the
fixed jaw's face along the closing axis (the TCP's y axis, signed from the fixed jaw towards the
moving one) find the moving jaw's face, on :data:`LINES` lines across a band of +-:data:`BAND`
along the approach axis centred on the TCP: the narrowest is the widest object of that height the
TCP can hold there (the gap of parallel fingers everywhere; at the tips of a jaw that swings open
the gap is wider than the object it stalls on). Rays hit only the gripper's geoms (MuJoCo's ``mj_ray``, the
gripper's geoms in a geom group of their own), each convex piece as MuJoCo collides it. A robust line fit (Theil-Sen) of the gap
over the joint positions where the jaws face each other gives the width at the closed and open
positions; samples more than :data:`OUTLIER` off it (jaw meshes that overlap when closed) are
left out. :class:`JawGap` keeps the samples and the line's largest error over them.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from xembody.errors import ConfigError

__all__ = ["BAND", "LINES", "SAMPLES", "JawGap", "measure_jaw_gap"]

#: Joint positions sampled from closed to open.
SAMPLES = 21
#: Half the band (m) along the approach axis, centred on the TCP, over which the gap is the
#: narrowest: the sides of the 40-44 mm cubes the tasks grasp, held 5 mm above their centre.
BAND = 0.015
#: Lines across the band, each a ray from the fixed jaw's face along the closing axis.
LINES = 7
#: Samples further than this (m) off the fitted line are left out of it and of :class:`JawGap`.
OUTLIER = 0.003
#: How far behind the fixed jaw's face (m) each ray starts.
SETBACK = 0.002
#: Geom groups the fixed and the moving jaw's geoms are put in, so a ray sees one jaw only.
_FIXED, _MOVING = 4, 5


@dataclass(frozen=True)
class JawGap:
    """The measured gap of a gripper joint: ``qpos`` and ``gap`` (m) of the samples on the line
    (module docstring); ``width_closed`` / ``width_open``: the line at the registry's closed and
    open positions (clipped at 0); ``residual``: its largest error over those samples (m)."""

    qpos: tuple[float, ...]
    gap: tuple[float, ...]
    width_closed: float
    width_open: float
    residual: float


def measure_jaw_gap(gripper_xml: str, joint: str, qpos_closed: float, qpos_open: float) -> JawGap:
    """The gap of ``joint`` (the first gripper joint; every servo gets the same command) between
    the jaws of ``gripper_xml``: the geoms ``joint`` moves, and the rest (the fixed jaw, or the
    finger of a second joint; module docstring)."""
    import mujoco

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
    # every servo gets the one command: the same fraction of its range as ``joint``'s
    servos = [
        (int(model.jnt_qposadr[model.actuator_trnid[a, 0]]), *model.actuator_ctrlrange[a])
        for a in range(model.nu)
    ]
    lo, hi = next(r for a, *r in servos if a == model.jnt_qposadr[model.joint(joint).id])
    geomid = np.zeros(1, np.int32)

    def ray(start: np.ndarray, direction: np.ndarray, group: int) -> float:
        """Distance to the first geom of jaw ``group`` on the ray (``nan`` if none)."""
        mask = np.zeros(6, np.uint8)
        mask[group] = 1
        dist = mujoco.mj_ray(model, data, start, direction, mask, 1, -1, geomid)
        return float(dist) if dist >= 0 else float("nan")

    qs = np.linspace(qpos_closed, qpos_open, SAMPLES)
    gaps = np.full(SAMPLES, np.nan)
    for k, q in enumerate(qs):
        t = (q - lo) / (hi - lo)
        for adr, a, b in servos:
            data.qpos[adr] = a + t * (b - a)
        mujoco.mj_kinematics(model, data)
        tcp = data.site_xpos[site].copy()
        y = data.site_xmat[site].reshape(3, 3)[:, 1]
        towards = np.mean([data.geom_xpos[ids[n]] for n in moving], axis=0) - np.mean(
            [data.geom_xpos[ids[n]] for n in fixed], axis=0
        )
        c = y if towards @ y >= 0 else -y
        approach = data.site_xmat[site].reshape(3, 3)[:, 2]
        across = []
        for off in np.linspace(-BAND, BAND, LINES):
            start = tcp + off * approach
            back = ray(start, -c, _FIXED)  # -> the fixed face
            if np.isfinite(back):  # fixed face -> moving face, along the closing axis; from
                # just behind the face, so touching jaws (the ray would start inside) read 0
                behind = start - (back + SETBACK) * c
                across.append(ray(behind, c, _MOVING) - SETBACK)
        if np.isfinite(across).any():
            gaps[k] = max(0.0, float(np.nanmin(across)))
    found = np.isfinite(gaps)
    if found.sum() < 3:
        raise ConfigError(
            f"gripper joint {joint!r}: the jaws face each other across the TCP at "
            f"{int(found.sum())} of {SAMPLES} positions from {qpos_closed:g} to {qpos_open:g}; "
            "the gap cannot be measured there (is --tcp-offset between the jaws?)"
        )
    from scipy.stats import theilslopes

    q, g = qs[found], gaps[found]
    # Theil-Sen: a sample off the line (jaw meshes that overlap when closed) does not tilt it
    fit = theilslopes(g, q, method="joint")  # intercept: median(g - slope q)
    slope, offset = float(fit.slope), float(fit.intercept)
    error = np.abs(slope * q + offset - g)
    inlier = error <= OUTLIER
    return JawGap(
        qpos=tuple(float(v) for v in q[inlier]),
        gap=tuple(float(v) for v in g[inlier]),
        width_closed=max(0.0, slope * qpos_closed + offset),
        width_open=max(0.0, slope * qpos_open + offset),
        residual=float(error[inlier].max()),
    )
