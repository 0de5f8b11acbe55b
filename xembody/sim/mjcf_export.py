"""Export the serial chain of a compiled MuJoCo model as a kinematic URDF.

MuJoCo and URDF describe a serial arm differently: a MuJoCo body is placed by ``body_pos`` /
``body_quat`` in its parent's frame and carries its joints (a hinge rotates about ``jnt_axis``
through ``jnt_pos``, both in the body's frame, by ``qpos - qpos0``); a URDF joint places its child
link by ``<origin>`` in the parent link's frame and rotates the child about ``<axis>`` in the child
frame. :func:`export_serial_urdf` maps one onto the other, one body to one link, so that every
exported link frame *is* its MuJoCo body frame:

- a body without joints becomes a ``fixed`` joint with the body's pose as origin;
- a hinge at the body origin becomes a ``revolute`` joint (``continuous`` if MuJoCo leaves it
  unlimited) with origin = body pose, axis = ``jnt_axis``, limits = ``jnt_range``;
- a hinge whose ``jnt_pos`` is not the body origin becomes a revolute joint into an extra link
  ``<link>_joint_frame`` at the joint position, then a fixed joint back to the body frame;
- a non-zero reference angle (``qpos0``) is folded into the origin rotation;
- ``slide`` joints become ``prismatic``; ball and free joints are refused.

Only kinematics are written (no meshes, no inertias). Numbers come from the compiled model in
float64 and are written with 17 significant digits; rotations go through
:mod:`xembody.robots.transforms` (scipy's ``Rotation``; MuJoCo's wxyz quaternions are rolled to
xyzw).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from xembody.errors import URDFError, closest
from xembody.robots.transforms import matrix_to_rpy, quat_xyzw_to_matrix, rotvec_to_matrix

#: ``matrix_to_rpy`` is re-exported for the export tools (defined in :mod:`xembody.robots.transforms`).
__all__ = ["ExportedChain", "export_serial_urdf", "matrix_to_rpy"]

_EPS = 1e-15


def _fmt(v: float) -> str:
    v = float(v)
    if abs(v) < _EPS:
        v = 0.0
    return format(v, ".17g")


@dataclass(frozen=True)
class ExportedChain:
    """An exported URDF and how its names map to the MuJoCo model.

    ``urdf``: the XML text; ``base_link`` / ``ee_link``: URDF names of the base and end bodies;
    ``joint_names``: URDF names of the moving joints, base to tip; ``mj_joint_names``: the MuJoCo
    joint each came from; ``joint_limits``: MuJoCo ranges (``None`` where unlimited).
    """

    urdf: str
    base_link: str
    ee_link: str
    joint_names: tuple[str, ...]
    mj_joint_names: tuple[str, ...]
    joint_limits: tuple[tuple[float, float] | None, ...]


def export_serial_urdf(
    model: Any,
    base_body: str,
    ee_body: str,
    *,
    robot_name: str,
    strip_prefix: str = "",
    comment: str = "",
) -> ExportedChain:
    """URDF of the chain ``base_body -> ee_body`` of a compiled ``mujoco.MjModel``.

    Link and joint names are the MuJoCo names with ``strip_prefix`` removed (e.g. ``robot0_``).
    The base body's own pose in the world is not part of the URDF: its frame is the URDF root.
    """
    import mujoco

    body_t, joint_t = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT

    def body_name(i: int) -> str:
        return str(mujoco.mj_id2name(model, body_t, i))

    def strip(name: str) -> str:
        return name[len(strip_prefix) :] if strip_prefix and name.startswith(strip_prefix) else name

    ids = {}
    for label, name in (("base_body", base_body), ("ee_body", ee_body)):
        i = int(mujoco.mj_name2id(model, body_t, name))
        if i < 0:
            bodies = [body_name(b) for b in range(model.nbody)]
            raise URDFError(f"{label}: no body {name!r} in the MuJoCo model{closest(name, bodies)}")
        ids[label] = i
    path = []
    b = ids["ee_body"]
    while b != ids["base_body"]:
        if b == 0:
            raise URDFError(
                f"ee_body: body {ee_body!r} is not a descendant of base_body {base_body!r}"
            )
        path.append(b)
        b = int(model.body_parentid[b])
    path.reverse()

    links: list[str] = [strip(base_body)]
    joints_xml: list[str] = []
    joint_names: list[str] = []
    mj_joint_names: list[str] = []
    limits: list[tuple[float, float] | None] = []
    parent_link = strip(base_body)

    def origin(p: np.ndarray, R: np.ndarray) -> str:
        xyz = " ".join(_fmt(v) for v in p)
        rpy = " ".join(_fmt(v) for v in matrix_to_rpy(R))
        return f'<origin xyz="{xyz}" rpy="{rpy}"/>'

    for b in path:
        name = strip(body_name(b))
        p_body = np.array(model.body_pos[b], dtype=np.float64)
        R_body = quat_xyzw_to_matrix(np.roll(np.array(model.body_quat[b], dtype=np.float64), -1))
        njnt = int(model.body_jntnum[b])
        if njnt == 0:
            joints_xml.append(
                f'  <joint name={quoteattr(name + "_fixed")} type="fixed">\n'
                f"    <parent link={quoteattr(parent_link)}/>\n"
                f"    <child link={quoteattr(name)}/>\n"
                f"    {origin(p_body, R_body)}\n  </joint>"
            )
            links.append(name)
            parent_link = name
            continue
        if njnt > 1:
            raise URDFError(
                f"body {body_name(b)!r}: {njnt} joints; a serial URDF needs at most one per body"
            )
        j = int(model.body_jntadr[b])
        jtype = int(model.jnt_type[j])
        mj_name = str(mujoco.mj_id2name(model, joint_t, j))
        if jtype not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            raise URDFError(
                f"joint {mj_name!r}: type {mujoco.mjtJoint(jtype).name} has no URDF equivalent "
                "(expected hinge or slide)"
            )
        hinge = jtype == mujoco.mjtJoint.mjJNT_HINGE
        axis = np.array(model.jnt_axis[j], dtype=np.float64)
        axis = axis / np.linalg.norm(axis)
        p_jnt = np.array(model.jnt_pos[j], dtype=np.float64)
        ref = float(model.qpos0[model.jnt_qposadr[j]])
        p_origin = p_body + R_body @ p_jnt
        R_origin = R_body
        if ref != 0.0:
            if hinge:
                R_origin = R_body @ rotvec_to_matrix(-ref * axis)
            else:
                p_origin = p_origin - R_body @ (axis * ref)
        offset = np.linalg.norm(p_jnt) > _EPS
        child = f"{name}_joint_frame" if offset else name
        limited = bool(model.jnt_limited[j])
        lo, hi = (float(v) for v in model.jnt_range[j])
        jname = strip(mj_name)
        if hinge:
            urdf_type = "revolute" if limited else "continuous"
        else:
            urdf_type = "prismatic"
            if not limited:
                raise URDFError(f"joint {mj_name!r}: an unlimited slide joint has no URDF form")
        limit_xml = (
            f'\n    <limit lower="{_fmt(lo)}" upper="{_fmt(hi)}" effort="0" velocity="0"/>'
            if limited
            else ""
        )
        joints_xml.append(
            f"  <joint name={quoteattr(jname)} type={quoteattr(urdf_type)}>\n"
            f"    <parent link={quoteattr(parent_link)}/>\n"
            f"    <child link={quoteattr(child)}/>\n"
            f"    {origin(p_origin, R_origin)}\n"
            f'    <axis xyz="{" ".join(_fmt(v) for v in axis)}"/>{limit_xml}\n  </joint>'
        )
        links.append(child)
        joint_names.append(jname)
        mj_joint_names.append(mj_name)
        limits.append((lo, hi) if limited else None)
        if offset:
            # the joint-frame link sits at the joint position: move back to the body frame
            joints_xml.append(
                f'  <joint name={quoteattr(name + "_joint_offset")} type="fixed">\n'
                f"    <parent link={quoteattr(child)}/>\n"
                f"    <child link={quoteattr(name)}/>\n"
                f"    {origin(-p_jnt, np.eye(3))}\n  </joint>"
            )
            links.append(name)
        parent_link = name

    head = f"<!-- {comment} -->\n" if comment else ""
    body = "\n".join(f"  <link name={quoteattr(n)}/>" for n in links)
    text = (
        f'<?xml version="1.0"?>\n{head}<robot name={quoteattr(robot_name)}>\n{body}\n'
        + "\n".join(joints_xml)
        + "\n</robot>\n"
    )
    return ExportedChain(
        urdf=text,
        base_link=strip(base_body),
        ee_link=strip(ee_body),
        joint_names=tuple(joint_names),
        mj_joint_names=tuple(mj_joint_names),
        joint_limits=tuple(limits),
    )
