"""A registered URDF arm as a MuJoCo model for robosuite (the ``mujoco_urdf`` simulator backend).

:func:`compile_arm` turns the registry entry's URDF into the MJCF of a robosuite robot model
(:mod:`xembody.sim.urdf_robot` registers it with robosuite), so that the robosuite task scenes,
controllers and grippers, and every xembody environment, expert and check, serve it unchanged:

1. **Checks** (each a one-line :class:`~xembody.errors.URDFError` naming the file, line and link):
   every ``<mesh>`` of the arm's links must exist (``package://`` and relative paths are resolved
   as :func:`~xembody.robots.urdf_validation.resolve_mesh_uri` does); every link moved by a joint
   must have an ``<inertial>`` with a positive mass and inertia, and at least one moving link
   must have collision geometry (an arm without either cannot be simulated; kinematics alone
   needed neither); every movable joint of the kept links is an arm joint.
2. **Compilation** by MuJoCo's own URDF importer (``<compiler strippath="false"
   discardvisual="true" fusestatic="false"/>``: absolute mesh paths, collision geometry only, one
   body per link), written back as MJCF by ``mj_saveLastXML``. Links outside the subtree of
   ``base_link`` are dropped, so the base link's frame is the robot's base (canonical frame, with
   ``T_canonical_urdfbase`` the identity).
3. **What robosuite expects** (the names of its ``assets/robots/*/robot.xml``): a root body
   ``base`` (the mount is attached to it; ``robot0_base`` is the canonical frame), an end-effector
   body ``right_hand`` at ``ee_link`` (the gripper is attached to it, and the ``eye_in_hand``
   wrist camera looks along its z axis), a ``robotview`` camera, and one torque ``motor`` per arm
   joint with ``ctrlrange`` = the URDF ``<limit effort>`` (:data:`DEFAULT_EFFORT` when the file
   gives none); contacts between a link and its parent link are excluded. Joint damping is the
   URDF's ``<dynamics damping>`` where it gives one, else robosuite's default (robot_model.py:
   0.1); the arm joints' friction loss is robosuite's 0.1 (:data:`ARM_FRICTIONLOSS`) and their
   armature robosuite's default ``5 / (i + 1)`` kg m^2 (what its OSC gains are tuned on), both
   scaled by :func:`armature_scale`, the square of the arm's median motor limit against Panda's
   (with the armature, the friction's dead band under OSC stays the built-ins'): robosuite's OSC
   scales every torque with the joint-space inertia, which the armature dominates, so an arm with
   small motors under the full default saturates them and oscillates at the torque limits
   (docs/simulate.md, "What ``--simulate`` builds").

A link named ``base`` or ``right_hand`` in the URDF is renamed ``urdf_base`` / ``urdf_right_hand``
in the MJCF (robosuite's names take precedence); joint names are kept, so the simulator's joints
are the registry's ``joint_names``.

The gripper, either way a robosuite gripper model at ``right_hand`` (:mod:`xembody.sim.urdf_robot`):

- **attached** (default): the links below ``ee_link``, and every branch off the links after the
  last arm joint (SO-101's jaw beside its ``gripper_frame_link``), are dropped, and a robosuite
  gripper is attached along :func:`approach_axis`;
- **own** (``own_gripper``: the URDF's gripper joints): the links after the last arm joint are cut
  into a gripper MJCF (:func:`_own_gripper`: one position servo per gripper joint over the
  registry's closed-open range, its force capped at :data:`GRIP_FORCE` at the TCP by
  :func:`_limit_grip`; every mesh split into convex pieces by :func:`_split_meshes`; the grip
  site at the registry's TCP; the pads for robosuite's ``important_geoms``, each jaw's pieces
  nearest the TCP).
"""

from __future__ import annotations

import copy
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from xembody.errors import URDFError
from xembody.robots.gripper_joints import GripperJoint

__all__ = [
    "ARMATURE_REFERENCE_EFFORT",
    "ARM_FRICTIONLOSS",
    "DEFAULT_EFFORT",
    "RESERVED_BODIES",
    "ArmMJCF",
    "armature_scale",
    "collision_label",
    "compile_arm",
    "default_armature",
    "tcp_distances",
]

#: Torque limit (N m or N) of an arm joint whose URDF ``<limit>`` gives no positive effort.
DEFAULT_EFFORT = 50.0
#: Motor torque (N m) robosuite's default armature and OSC gains go with: its Panda's first four
#: joints (robosuite panda/robot.xml ctrlrange).
ARMATURE_REFERENCE_EFFORT = 80.0


#: Dry friction (N m) of the arm joints before :func:`armature_scale`: robosuite's default
#: (robot_model.py), whatever the URDF's ``<dynamics friction>``. robosuite's OSC has no friction
#: compensation, so friction is a dead band of the common action, of about ``friction / (kp *
#: inertia)``; scaled with the armature, the band is the built-ins'. z1's URDF 1-2 N m held its TCP
#: 1.1-2.4 deg off the goal while translating and holding, and SO-101's unscaled 0.1 N m 1.4-3.4
#: deg (``xembody robots calibrate``); scaled, both pass. A real arm's drive compensates its own
#: friction; the gripper joints keep the URDF's (:func:`_limit_grip`).
ARM_FRICTIONLOSS = 0.1


def default_armature(i: int) -> float:
    """robosuite's default armature of arm joint ``i`` (0-based; robot_model.py), kg m^2."""
    return 5.0 / (i + 1)


def armature_scale(efforts: Sequence[float]) -> float:
    """The factor on :func:`default_armature` of an arm with motor limits ``efforts``:
    ``min(1, (median(efforts) / ARMATURE_REFERENCE_EFFORT) ** 2)`` (1 for Panda, UR3; 0.14 for
    z1's 30 N m motors, 0.016 for SO-101's 10 N m servos). Squared as a gear's: its ratio scales
    the motor's torque once and the rotor's reflected inertia twice. Linear (0.125), SO-101's
    shoulder and elbow saturated at the first step of 23 of 150 LiftLow episodes and the arm
    folded onto the table; squared, those 23 succeed."""
    import statistics

    return min(1.0, (statistics.median(efforts) / ARMATURE_REFERENCE_EFFORT) ** 2)


#: robosuite's body names, renamed in the URDF when a link uses them.
RESERVED_BODIES = ("base", "right_hand")
#: robosuite UR5e's wrist camera (pos, quat in the end-effector body): looks along +z.
EYE_IN_HAND = ("0.05 0 0", "0 0.707108 0.707108 0")
ROBOT_VIEW = ("1.0 0 0.4", "0.653 0.271 0.271 0.653")


@dataclass(frozen=True)
class ArmMJCF:
    """The MJCF of one registered URDF arm (see the module docstring).

    ``robot_xml``: the robosuite robot model; ``efforts``: the motor limit of each arm joint
    (registry order).
    """

    robot_xml: str
    joint_names: tuple[str, ...]
    efforts: tuple[float, ...]
    #: rotation of the attached gripper's mount (``right_hand``) in the ``ee_link`` frame, wxyz
    mount_quat_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    #: the URDF's own gripper as a robosuite gripper model (``own_gripper``), else ``None``
    gripper_xml: str | None = None
    #: the own gripper's (left, right) finger-pad geoms
    gripper_pads: tuple[tuple[str, ...], tuple[str, ...]] = ((), ())
    #: the own gripper's (left, right) jaws: every geom of each side (the pads are their pieces
    #: nearest the TCP)
    gripper_jaws: tuple[tuple[str, ...], tuple[str, ...]] = ((), ())


#: ``right_hand`` rotation (wxyz) that points the attached gripper's z along an ee_link axis.
MOUNT_QUATS: dict[str, tuple[float, float, float, float]] = {
    "+z": (1.0, 0.0, 0.0, 0.0),
    "-z": (0.0, 1.0, 0.0, 0.0),
    "+x": (0.7071067811865476, 0.0, 0.7071067811865476, 0.0),
    "-x": (0.7071067811865476, 0.0, -0.7071067811865476, 0.0),
    "+y": (0.7071067811865476, -0.7071067811865476, 0.0, 0.0),
    "-y": (0.7071067811865476, 0.7071067811865476, 0.0, 0.0),
}


def approach_axis(model: Any, base_link: str, ee_link: str) -> str:
    """The ``ee_link`` axis an attached gripper points along (``"+z"``, ``"-x"``, ...).

    The axis of the last arm joint (the tool roll of a wrist), expressed in the ``ee_link`` frame
    and snapped to the nearest frame axis, signed away from the arm: along the offset from that
    joint to ``ee_link`` (UR ``tool0``: +z; Unitree z1 ``link06``: +x), or along the joint's own
    offset from its parent when ``ee_link`` is the joint's link.
    """
    import numpy as np

    chain = model.chain(base_link, ee_link)
    joints = list(chain.joints)
    moving = [
        i for i, j in enumerate(joints) if j.info.type in ("revolute", "continuous", "prismatic")
    ]
    last = moving[-1]
    T = np.eye(4)
    for j in joints[last + 1 :]:
        T = T @ np.asarray(j.origin)
    R_je = T[:3, :3]
    axis = R_je.T @ np.asarray(joints[last].axis, dtype=np.float64)
    d = T[:3, 3]
    if np.linalg.norm(d) < 1e-6:
        origin = np.asarray(joints[last].origin)
        d = origin[:3, :3].T @ origin[:3, 3]
    d = R_je.T @ d
    i = int(np.argmax(np.abs(axis)))
    sign = np.sign(axis[i]) * (np.sign(axis @ d) or 1.0)
    return f"{'+' if sign >= 0 else '-'}{'xyz'[i]}"


def _fail(path: Path, element: Any, message: str) -> URDFError:
    from xembody.robots.urdf_model import source_line

    line = source_line(element)
    return URDFError(f"{path}:{line}: {message}" if line else f"{path}: {message}")


def _positive(text: str | None) -> bool:
    try:
        return text is not None and math.isfinite(float(text)) and float(text) > 0
    except ValueError:
        return False


def _check_link(path: Path, link: Any, moving: bool) -> None:
    """Meshes exist (resolved in place to absolute paths); a moving link has mass and collision."""
    from xembody.robots.urdf_validation import resolve_mesh_uri

    name = link.get("name")
    for mesh in link.iter("mesh"):
        uri = mesh.get("filename") or ""
        found = resolve_mesh_uri(uri, path.resolve().parent) if uri else None
        if found is None:
            raise _fail(path, mesh, f"link {name!r}: mesh file {uri!r} not found")
        mesh.set("filename", str(found.resolve()))
    if not moving:
        return
    inertial = link.find("inertial")
    mass = inertial.find("mass") if inertial is not None else None
    inertia = inertial.find("inertia") if inertial is not None else None
    if mass is None or not _positive(mass.get("value")):
        raise _fail(
            path,
            link,
            f"link {name!r} moves but has no <inertial> with a positive <mass>: the simulator "
            "needs the mass and inertia of every moving link",
        )
    if inertia is None or not any(_positive(inertia.get(k)) for k in ("ixx", "iyy", "izz")):
        raise _fail(path, link, f"link {name!r} moves but its <inertial> has no positive <inertia>")


def _subtree(children: dict[str, list[Any]], root: str) -> list[str]:
    """Link names of the subtree under ``root`` (``root`` first), depth first."""
    out, stack = [], [root]
    while stack:
        link = stack.pop()
        out.append(link)
        stack.extend(j.find("child").get("link") for j in children.get(link, []))
    return out


def _compile(root: Any, path: Path) -> Any:
    """``mujoco.MjModel`` of the (edited) URDF element tree, errors as :class:`URDFError`."""
    import mujoco
    from lxml import etree

    text = etree.tostring(root, encoding="unicode")
    try:
        return mujoco.MjModel.from_xml_string(text)
    except ValueError as exc:
        msg = " ".join(str(exc).split())
        raise URDFError(f"{path}: MuJoCo cannot compile the URDF: {msg}") from None


def _saved_mjcf(model: Any) -> Any:
    """The MJCF element tree of ``model`` (MuJoCo's ``mj_saveLastXML``)."""
    import xml.etree.ElementTree as ET

    import mujoco

    fd, name = tempfile.mkstemp(suffix=".xml", prefix="xembody-urdf-")
    os.close(fd)
    try:
        mujoco.mj_saveLastXML(name, model)
        return ET.parse(name).getroot()
    finally:
        os.unlink(name)


def _name_geoms(body: Any) -> None:
    """Name the unnamed geoms ``<body>_col<k>`` (robosuite prefixes and finds geoms by name)."""
    for b in body.iter("body"):
        k = 0
        for g in b.findall("geom"):
            if not g.get("name"):
                g.set("name", f"{b.get('name')}_col{k}")
                k += 1


def compile_arm(
    urdf: str | os.PathLike[str],
    *,
    base_link: str,
    ee_link: str,
    joint_names: Sequence[str],
    gripper_roll_deg: float = 0.0,
    own_gripper: Sequence[str] = (),
    T_ee_tcp: Any = None,
    gripper_qpos: tuple[float, float] | None = None,
) -> ArmMJCF:
    """The robosuite MJCF of the arm ``base_link -> ee_link`` of ``urdf`` (module docstring).

    Everything below ``ee_link``, and every branch off the links after the last arm joint, is
    dropped (the URDF's own gripper); the robosuite gripper attached at ``right_hand`` points
    along :func:`approach_axis`, turned by ``gripper_roll_deg`` about it.

    With ``own_gripper`` (the URDF's gripper joints) the links after the last arm joint are kept
    and become a robosuite gripper model instead (:attr:`ArmMJCF.gripper_xml`, see
    :func:`_own_gripper`), mounted at ``right_hand`` on the link of the last arm joint, with its
    grip site at ``T_ee_tcp  # (4, 4)`` of ``ee_link``, each servo's range the registry's
    ``gripper_qpos = (closed, open)`` where it lies within the joint's URDF range.
    """
    import xml.etree.ElementTree as ET

    from xembody.robots.urdf_model import MOVABLE_TYPES, load_urdf

    path = Path(urdf)
    model = load_urdf(path)
    root = copy.deepcopy(model.root)
    links = {link.get("name"): link for link in root.findall("link")}
    joints = root.findall("joint")
    children: dict[str, list[Any]] = {}
    for j in joints:
        children.setdefault(j.find("parent").get("link"), []).append(j)
    if base_link not in links or ee_link not in links:
        raise URDFError(f"{path}: base_link {base_link!r} or ee_link {ee_link!r} not in the URDF")
    keep = set(_subtree(children, base_link))
    below_ee = set(_subtree(children, ee_link)) - {ee_link}
    movable = {j.get("name"): j for j in joints if j.get("type") in MOVABLE_TYPES}
    arm = list(joint_names)
    for name in arm:
        if name not in movable:
            raise URDFError(f"{path}: arm joint {name!r} is not a movable joint of the URDF")
    chain = model.chain(base_link, ee_link)
    last = max(i for i, j in enumerate(chain.joints) if j.info.type in MOVABLE_TYPES)
    hand_link = chain.links[last + 1]  # the link of the last arm joint
    tail = set(_subtree(children, hand_link)) - {hand_link}
    own = tuple(own_gripper)
    if own:
        from xembody.robots.gripper_joints import gripper_joints

        listed = [g for g in own if g in model.joints and model.joints[g].mimic not in own]
        found = gripper_joints(path, model.joints, listed, gripper_qpos)
        extra = sorted(set(own) - {g.name for g in found})
        if extra:
            raise URDFError(
                f"{path}: gripper joint(s) {extra} mimic no gripper joint and are not driven: list "
                "them with the gripper joints"
            )
        own = tuple(g.name for g in found)
        bad = [
            g for g in own if g not in movable or movable[g].find("child").get("link") not in tail
        ]
        if bad:
            raise URDFError(
                f"{path}: gripper joint(s) {bad} not found after the last arm joint (movable joints "
                f"there: {[n for n, j in movable.items() if j.find('child').get('link') in tail]})"
            )
    else:
        keep -= below_ee
        # the URDF's own gripper may also hang beside ee_link (SO-101's jaw): every branch off
        # the links after the last arm joint goes too
        for link in chain.links[last + 1 :]:
            for j in children.get(link, []):
                child = j.find("child").get("link")
                if child not in chain.links:
                    keep -= set(_subtree(children, child))
    for name, j in movable.items():
        child = j.find("child").get("link")
        if child in keep and name not in arm and name not in own:
            raise _fail(
                path,
                j,
                f"joint {name!r} is movable but not an arm joint of the chain "
                f"{base_link!r} -> {ee_link!r}; the simulator would leave it unactuated",
            )
    # drop what is not simulated; check (and resolve the meshes of) what is: a link moved by its
    # own joint needs mass and inertia
    moving = {j.find("child").get("link") for j in joints if j.get("type") in MOVABLE_TYPES} & keep
    for name, link in links.items():
        if name not in keep:
            root.remove(link)
        else:
            _check_link(path, link, name in moving)
    if moving and not any(links[n].find("collision") is not None for n in moving):
        raise URDFError(
            f"{path}: no moving link has <collision> geometry ({', '.join(sorted(moving))}): the "
            "simulated arm would pass through the table and the objects"
        )
    for j in joints:
        if j.find("child").get("link") not in keep or j.find("parent").get("link") not in keep:
            root.remove(j)
    rename = {n: f"urdf_{n}" for n in RESERVED_BODIES if n in keep}
    for link in root.findall("link"):
        link.set("name", rename.get(link.get("name"), link.get("name")))
    for j in root.findall("joint"):
        for tag in ("parent", "child"):
            el = j.find(tag)
            el.set("link", rename.get(el.get("link"), el.get("link")))
    for el in root.findall("mujoco"):
        root.remove(el)
    mj = root.makeelement("mujoco", {})
    mj.append(
        mj.makeelement(
            "compiler", {"strippath": "false", "discardvisual": "true", "fusestatic": "false"}
        )
    )
    root.insert(0, mj)
    compiled = _compile(root, path)
    mjcf = _saved_mjcf(compiled)

    worldbody = mjcf.find("worldbody")
    assert worldbody is not None
    base = ET.Element("body", {"name": "base", "pos": "0 0 0"})
    ET.SubElement(base, "inertial", {"pos": "0 0 0", "mass": "0", "diaginertia": "0 0 0"})
    ET.SubElement(
        base,
        "camera",
        {"mode": "fixed", "name": "robotview", "pos": ROBOT_VIEW[0], "quat": ROBOT_VIEW[1]},
    )
    # robosuite's arm reference site (its controllers read ``right_center``)
    ET.SubElement(
        base,
        "site",
        {
            "name": "right_center",
            "pos": "0 0 0",
            "size": "0.01",
            "rgba": "1 0.3 0.3 1",
            "group": "2",
        },
    )
    for el in list(worldbody):
        worldbody.remove(el)
        base.append(el)
    worldbody.append(base)
    ee_name = rename.get(hand_link if own else ee_link, hand_link if own else ee_link)
    ee_body = next((b for b in base.iter("body") if b.get("name") == ee_name), None)
    if ee_body is None:
        raise URDFError(f"{path}: ee_link {ee_link!r} has no body in the compiled model")
    _name_geoms(base)
    gripper_xml: str | None = None
    pads: tuple[tuple[str, ...], tuple[str, ...]] = ((), ())
    jaws: tuple[tuple[str, ...], tuple[str, ...]] = ((), ())
    if own:
        import numpy as np

        T_hand_ee = np.eye(4)
        for j in chain.joints[last + 1 :]:
            T_hand_ee = T_hand_ee @ np.asarray(j.origin)
        gripper_xml, pads, jaws = _own_gripper(
            mjcf,
            ee_body,
            found,
            T_hand_ee @ (np.eye(4) if T_ee_tcp is None else np.asarray(T_ee_tcp)),
            movable,
            model.robot_name,
        )
    w, x, y, z = MOUNT_QUATS[approach_axis(model, base_link, ee_link)]
    half = math.radians(gripper_roll_deg) / 2  # then about the approach axis (mount z)
    c, s_ = math.cos(half), math.sin(half)
    mount = (w * c - z * s_, x * c + y * s_, y * c - x * s_, z * c + w * s_)
    if own:
        mount = (1.0, 0.0, 0.0, 0.0)  # the gripper model keeps the link's own frame
    hand = ET.SubElement(
        ee_body,
        "body",
        {"name": "right_hand", "pos": "0 0 0", "quat": " ".join(f"{v:g}" for v in mount)},
    )
    ET.SubElement(
        hand,
        "camera",
        {
            "mode": "fixed",
            "name": "eye_in_hand",
            "pos": EYE_IN_HAND[0],
            "quat": EYE_IN_HAND[1],
            "fovy": "75",
        },
    )
    # adjacent links never collide (as in the URDF world: ROS, MoveIt). MuJoCo filters parent and
    # child only below a moving parent; a link jointed to a static one (the base) would rub on it.
    contact = mjcf.find("contact")
    if contact is None:
        contact = ET.SubElement(mjcf, "contact")
    for parent in base.iter("body"):
        for child in parent.findall("body"):
            if child.find("joint") is not None:
                ET.SubElement(
                    contact,
                    "exclude",
                    {"body1": str(parent.get("name")), "body2": str(child.get("name"))},
                )
    efforts: list[float] = []
    actuator = mjcf.find("actuator")
    if actuator is None:
        actuator = ET.SubElement(mjcf, "actuator")
    for i, name in enumerate(arm):
        limit = movable[name].find("limit")
        effort = limit.get("effort") if limit is not None else None
        e = float(str(effort)) if _positive(effort) else DEFAULT_EFFORT
        efforts.append(e)
        ET.SubElement(
            actuator,
            "motor",
            {
                "name": f"torq_j{i + 1}",
                "joint": name,
                "ctrllimited": "true",
                "ctrlrange": f"{-e:g} {e:g}",
            },
        )
    scale = armature_scale(efforts)
    for j in base.iter("joint"):
        j.attrib.pop("actuatorfrcrange", None)
        if j.get("name") in arm:
            j.set("armature", f"{scale * default_armature(arm.index(str(j.get('name')))):.6g}")
            j.set("frictionloss", f"{scale * ARM_FRICTIONLOSS:.6g}")
    ET.indent(mjcf)
    return ArmMJCF(
        robot_xml=ET.tostring(mjcf, encoding="unicode"),
        joint_names=tuple(arm),
        efforts=tuple(efforts),
        mount_quat_wxyz=mount,
        gripper_xml=gripper_xml,
        gripper_pads=pads,
        gripper_jaws=jaws,
    )


#: Position-servo stiffness of an own gripper joint: its URDF effort over this fraction of its range.
GRIPPER_KP_RANGE = 0.25
#: Force (N) an own gripper's jaw presses with at the grip site at most: robosuite's PandaGripper
#: finger servo limit (panda_gripper.xml ``forcerange``). A URDF's effort is its motor's, often far
#: more: z1's 30 N m at 85 mm would squeeze 350 N, and MuJoCo's soft contacts let the jaws sink
#: 20 mm into the cube.
GRIP_FORCE = 20.0
#: Armature of an own gripper joint (kg m^2 or kg): keeps the servo stable at MuJoCo's 2 ms step.
GRIPPER_ARMATURE = 0.05
#: The jaws' contact: robosuite's PandaGripper finger pads (panda_gripper.xml), the contact of the
#: built-in arms' fingers (robosuite's Robotiq fingers use the same time constant). MuJoCo's
#: softer default lets a jaw sink millimetres into the cube it holds.
JAW_CONTACT = {"solref": "0.01 0.5", "friction": "2 0.05 0.0001", "condim": "4"}
#: The equality that couples a ``<mimic>`` follower to its leader: MuJoCo's stiffest time constant
#: at robosuite's 2 ms step (twice the step); at MuJoCo's softer default a follower pressed by the
#: cube lags its leader by millimetres.
MIMIC_SOLREF = "0.004 1"
#: Damping of the own gripper's position servos, as a ratio of critical (MuJoCo's ``dampratio``):
#: a URDF rarely damps its gripper joints (SO-101's jaw: not at all), and an undamped servo
#: swings the jaw far past a step of its command.
GRIPPER_DAMPRATIO = 1.0


def _own_gripper(
    mjcf: Any,
    hand: Any,
    joints: tuple[GripperJoint, ...],
    T_hand_tcp: Any,
    movable: dict[str, Any],
    name: str,
) -> tuple[str, tuple[tuple[str, ...], tuple[str, ...]], tuple[tuple[str, ...], tuple[str, ...]]]:
    """Move the gripper below ``hand`` (its geoms and child bodies) into a robosuite gripper MJCF.

    The root body ``gripper_root`` sits at ``hand``'s frame; ``eef`` (``grip_site``) at
    ``T_hand_tcp``. Each joint that drives a jaw (:class:`~xembody.robots.gripper_joints.GripperJoint`)
    gets one position servo over its closed-open range where that lies within its URDF range
    (all driven by the one command), stiffness :data:`GRIPPER_KP_RANGE`, force limited by
    :func:`_limit_grip`; each ``<mimic>`` follower an equality constraint to its leader (MuJoCo's
    ``<joint polycoef>``: ``follower = offset + multiplier * leader``) and no servo. The gripper's
    bodies do not collide with each other: a URDF's fingers often overlap when closed (Panda's do),
    and their contact would push them through each other past their joint limits, where they
    stay; the joint limits bound their travel instead. The pads
    (``important_geoms``) are the geoms moved by the first gripper joint ("right") and by the
    other jaws ("left": the subtrees of the joints outside the first one's, or the fixed jaw: the
    geoms of the other links below the hand, else the hand link's own nearest the TCP,
    :func:`_fixed_jaw`); returns the MJCF, the ``(left, right)`` pads and the ``(left, right)``
    jaws (every geom of each side).
    """
    import xml.etree.ElementTree as ET

    import numpy as np

    from xembody.robots.transforms import matrix_to_quat_xyzw

    out = ET.Element("mujoco", {"model": f"{name}_gripper"})
    ET.SubElement(out, "compiler", {"angle": "radian"})
    asset = ET.SubElement(out, "asset")
    world = ET.SubElement(out, "worldbody")
    root = ET.SubElement(world, "body", {"name": "gripper_root", "pos": "0 0 0"})
    ET.SubElement(
        root, "site", {"name": "ft_frame", "pos": "0 0 0", "size": "0.01 0.01 0.01",
                       "rgba": "1 0 0 1", "type": "sphere", "group": "1"}
    )  # fmt: skip
    for el in list(hand):
        if el.tag in ("geom", "body"):
            hand.remove(el)
            root.append(el)
    q = matrix_to_quat_xyzw(np.asarray(T_hand_tcp)[:3, :3])
    eef = ET.SubElement(
        root, "body", {"name": "eef", "pos": " ".join(f"{v:.9g}" for v in T_hand_tcp[:3, 3]),
                       "quat": f"{q[3]:.9g} {q[0]:.9g} {q[1]:.9g} {q[2]:.9g}"}
    )  # fmt: skip
    ET.SubElement(eef, "site", {"name": "grip_site", "pos": "0 0 0", "size": "0.01 0.01 0.01",
                                "rgba": "1 0 0 0.5", "type": "sphere", "group": "1"})  # fmt: skip
    ET.SubElement(eef, "site", {"name": "grip_site_cylinder", "pos": "0 0 0", "size": "0.005 10",
                                "rgba": "0 1 0 0.3", "type": "cylinder", "group": "1"})  # fmt: skip
    used = {g.get("mesh") for g in root.iter("geom") if g.get("mesh")}
    src = mjcf.find("asset")
    for mesh in [] if src is None else list(src):
        if mesh.get("name") in used:
            asset.append(copy.deepcopy(mesh))
    _split_meshes(root, asset)
    actuator = ET.SubElement(out, "actuator")
    equality = ET.SubElement(out, "equality")

    def body_of(jname: str) -> Any:
        return next(
            b for b in root.iter("body") if any(j.get("name") == jname for j in b.findall("joint"))
        )

    for gj in joints:
        joint = next(j for j in body_of(gj.name).findall("joint") if j.get("name") == gj.name)
        joint.set("armature", f"{GRIPPER_ARMATURE:g}")
        if not gj.driven:
            ET.SubElement(
                equality, "joint",
                {"name": f"mimic_{gj.name}", "joint1": gj.name, "joint2": str(gj.leader),
                 "polycoef": f"{gj.offset:.9g} {gj.multiplier:.9g} 0 0 0", "solref": MIMIC_SOLREF},
            )  # fmt: skip
            continue
        lo, hi = (float(v) for v in str(joint.get("range")).split())
        ctrl = (lo, hi)
        if lo <= min(gj.closed, gj.open) and max(gj.closed, gj.open) <= hi:
            ctrl = (min(gj.closed, gj.open), max(gj.closed, gj.open))
        limit = movable[gj.name].find("limit")
        effort = (
            float(str(limit.get("effort")))
            if limit is not None and _positive(limit.get("effort"))
            else DEFAULT_EFFORT
        )
        ET.SubElement(
            actuator, "position",
            {"name": f"gripper_{gj.name}", "joint": gj.name, "ctrllimited": "true",
             "ctrlrange": f"{ctrl[0]:g} {ctrl[1]:g}", "kp": f"{effort / (GRIPPER_KP_RANGE * (hi - lo)):g}",
             "dampratio": f"{GRIPPER_DAMPRATIO:g}",
             "forcelimited": "true", "forcerange": f"{-effort:g} {effort:g}"},
        )  # fmt: skip
    # the jaws: the first joint's subtree, and the subtrees of the joints outside it
    first = body_of(joints[0].name)
    right = [str(g.get("name")) for g in first.iter("geom")]
    others = [body_of(gj.name) for gj in joints[1:]]
    inside = {id(b) for b in first.iter("body")}
    tops = [b for b in others if id(b) not in inside]
    tops = [b for b in tops if not any(b is not o and b in set(o.iter("body")) for o in tops)]
    sides = [right] + ([[str(g.get("name")) for b in tops for g in b.iter("geom")]] if tops else [])
    contact = ET.SubElement(out, "contact")
    bodies = [str(b.get("name")) for b in root.iter("body")]
    for i, b1 in enumerate(bodies):  # the gripper's own parts never touch each other
        for b2 in bodies[i + 1 :]:
            ET.SubElement(contact, "exclude", {"body1": b1, "body2": b2})
    sensor = ET.SubElement(out, "sensor")
    ET.SubElement(sensor, "force", {"name": "force_ee", "site": "ft_frame"})
    ET.SubElement(sensor, "torque", {"name": "torque_ee", "site": "ft_frame"})
    _limit_grip(out, joints)
    ET.indent(out)
    xml = ET.tostring(out, encoding="unicode")
    moving = {g for side in sides for g in side}
    if len(sides) == 1:  # the fixed jaw: the other links' geoms below the hand, else the hand's
        fixed = [str(g.get("name")) for b in root.findall("body") for g in b.iter("geom")]
        fixed = [g for g in fixed if g not in moving] or _fixed_jaw(
            xml, [str(g.get("name")) for g in root.findall("geom")], hand.get("name")
        )
        sides.append(fixed)
    split = [g for side in sides for g in side if _piece_of(g)[1] is not None]
    dist = tcp_distances(xml, split) if split else {}
    left, right_pads = (_jaw_pieces(side, dist) for side in (sides[1], sides[0]))
    jaw_geoms = {g for side in sides for g in side}
    for geom in root.iter("geom"):  # the jaws touch objects as robosuite's finger pads do
        if geom.get("name") in jaw_geoms:
            geom.attrib.update(JAW_CONTACT)
    xml = ET.tostring(out, encoding="unicode")
    return xml, (left, right_pads), (tuple(sides[1]), tuple(sides[0]))


def _limit_grip(out: Any, joints: Sequence[GripperJoint]) -> None:
    """Cap each gripper servo of the gripper MJCF ``out`` so that, stalled on an object, each jaw
    it moves presses with :data:`GRIP_FORCE` at the grip site (a hinge: that times its distance
    from the joint axis), plus the joints' dry friction (``frictionloss``, the URDF's ``<dynamics
    friction>``), or at the URDF effort where that is lower. A servo moves its own jaw and those
    of its ``<mimic>`` followers (each through its multiplier): it presses for all of them."""
    import xml.etree.ElementTree as ET

    import mujoco
    import numpy as np

    model = mujoco.MjModel.from_xml_string(ET.tostring(out, encoding="unicode"))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    site = data.site_xpos[model.site("grip_site").id]

    def press(name: str) -> float:
        """The torque (force) joint ``name`` needs for GRIP_FORCE at the TCP, with its friction."""
        j = model.joint(name).id
        lever = 1.0
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            lever = float(np.linalg.norm(np.cross(site - data.xanchor[j], data.xaxis[j])))
        return GRIP_FORCE * lever + float(model.dof_frictionloss[model.jnt_dofadr[j]])

    def gain(name: str) -> float:
        """How far joint ``name`` moves per unit of its driving joint (the mimic chain's product)."""
        gj = next(g for g in joints if g.name == name)
        return 1.0 if gj.leader is None else gj.multiplier * gain(gj.leader)

    def driver(name: str) -> str:
        gj = next(g for g in joints if g.name == name)
        return name if gj.leader is None else driver(gj.leader)

    for el in out.find("actuator").findall("position"):
        jname = str(el.get("joint"))
        need = sum(abs(gain(g.name)) * press(g.name) for g in joints if driver(g.name) == jname)
        effort = float(str(el.get("forcerange")).split()[1])
        cap = min(effort, need)
        el.set("forcerange", f"{-cap:.6g} {cap:.6g}")


def _split_meshes(root: Any, asset: Any) -> None:
    """Replace each mesh geom below ``root`` by one geom per convex piece of its mesh
    (:func:`~xembody.sim.convex_pieces.convex_pieces`): ``<geom>_part<i>`` on the mesh asset
    ``<mesh>_part<i>``, with the geom's pose and the asset's scale. MuJoCo collides a mesh as its
    hull, which fills the mouth of an L-shaped jaw."""
    from xembody.sim.convex_pieces import convex_pieces

    meshes = {m.get("name"): m for m in asset.findall("mesh")}
    split: dict[str, int] = {}
    for body in list(root.iter("body")):  # ``root`` itself first
        for geom in list(body):
            name = geom.get("mesh")
            if geom.tag != "geom" or name not in meshes:
                continue
            if name not in split:
                pieces = convex_pieces(str(meshes[name].get("file")))
                split[name] = len(pieces) if len(pieces) > 1 else 0
                for k, piece in enumerate(pieces if len(pieces) > 1 else ()):
                    part = copy.deepcopy(meshes[name])
                    part.set("name", f"{name}_part{k}")
                    part.set("file", str(piece))
                    part.set("content_type", "model/stl")
                    asset.append(part)
                if split[name]:
                    asset.remove(meshes[name])
            if not split[name]:
                continue
            i = list(body).index(geom)
            body.remove(geom)
            for k in reversed(range(split[name])):
                part = copy.deepcopy(geom)
                part.set("mesh", f"{name}_part{k}")
                part.set("name", f"{geom.get('name')}_part{k}")
                body.insert(i, part)


def _piece_of(geom: str) -> tuple[str, int | None]:
    """``(whole geom, piece index)`` of a convex piece ``<geom>_part<i>`` (:func:`_split_meshes`);
    ``(geom, None)`` for a geom that was not split."""
    import re

    found = re.fullmatch(r"(.*)_part(\d+)", geom)
    return (found.group(1), int(found.group(2))) if found else (geom, None)


def _jaw_pieces(geoms: Sequence[str], dist: dict[str, float]) -> tuple[str, ...]:
    """``geoms`` with each split mesh (:func:`_split_meshes`) narrowed to its pieces that form the
    jaw: those within :data:`FIXED_JAW_TOL` of its piece nearest the grip site (``dist``: each
    piece's :func:`tcp_distances`, joints at 0). The jaw's face, not the wrist housing cast in the
    same mesh, is where it touches an object."""
    nearest: dict[str, float] = {}
    for g in (g for g in geoms if g in dist):
        whole = _piece_of(g)[0]
        nearest[whole] = min(nearest.get(whole, math.inf), dist[g])
    return tuple(
        g for g in geoms if g not in dist or dist[g] <= nearest[_piece_of(g)[0]] + FIXED_JAW_TOL
    )


#: Geoms of the hand link within this distance (m) of its nearest one to the TCP form the fixed jaw.
FIXED_JAW_TOL = 0.005


def _fixed_jaw(xml: str, candidates: list[str], link: Any) -> list[str]:
    """The fixed jaw of a one-jaw gripper whose fixed finger is part of the hand link (SO-101's
    ``gripper_link``: its wrist servo and its fixed jaw): the ``candidates`` (the hand link's
    collision geoms) nearest the grip site (:func:`tcp_distances`), within
    :data:`FIXED_JAW_TOL` of the nearest."""
    if not candidates:
        raise URDFError(
            f"link {link!r}: the gripper has one moving jaw and no fixed one: no collision geometry "
            "on the link of the last arm joint or below it besides the moving jaw"
        )
    dist = tcp_distances(xml, candidates)
    nearest = min(dist.values())
    return [g for g in candidates if dist[g] <= nearest + FIXED_JAW_TOL]


def tcp_distances(gripper_xml: str, geoms: Sequence[str]) -> dict[str, float]:
    """Distance (m) from the grip site of an own-gripper MJCF (:func:`_own_gripper`, joints at 0)
    to each of its collision ``geoms``: MuJoCo's geom distance from a point at the site, on the
    convex hulls the simulator collides; negative inside a geom."""
    import xml.etree.ElementTree as ET

    import mujoco
    import numpy as np

    probe = ET.fromstring(gripper_xml)
    eef = next(b for b in probe.iter("body") if b.get("name") == "eef")
    ET.SubElement(eef, "geom", {"name": "xembody_tcp_probe", "type": "sphere", "size": "1e-4",
                                "contype": "0", "conaffinity": "0", "mass": "0"})  # fmt: skip
    model = mujoco.MjModel.from_xml_string(ET.tostring(probe, encoding="unicode"))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    tcp = model.geom("xembody_tcp_probe").id
    fromto = np.zeros(6)
    return {
        g: float(mujoco.mj_geomDistance(model, data, tcp, model.geom(g).id, 1.0, fromto))
        for g in geoms
    }


def collision_label(geoms: Sequence[str]) -> str:
    """``"link 'L' <collision> k"`` for each generated geom name ``L_col<k-1>`` (:func:`_name_geoms`),
    joined by commas; the convex pieces ``L_col<k-1>_part<p-1>`` (:func:`_split_meshes`) of one
    geom as one ``"link 'L' <collision> k (convex pieces p, q)"``."""
    pieces: dict[str, list[int]] = {}
    for geom in geoms:
        base, part = _piece_of(geom)
        pieces.setdefault(base, []).extend([] if part is None else [part + 1])
    labels = []
    for base, parts in pieces.items():
        link, k = base.rsplit("_col", 1)
        label = f"link {link!r} <collision> {int(k) + 1}"
        if parts:
            label += f" (convex piece{'s' if len(parts) > 1 else ''} {', '.join(map(str, parts))})"
        labels.append(label)
    return ", ".join(labels)
