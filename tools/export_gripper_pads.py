"""Add the finger-pad chains of each built-in robosuite gripper to its robot's URDF and registry.

The state's ``gripper_width`` is the physical gap between the finger pads (docs/conventions.md,
"Gripper"). For a linkage gripper (Robotiq 2F-85/140, the xArm gripper, the Jaco hand) the gap is
not a linear function of one joint: the driver joint reads "closed" while the compliant inner
fingers still hold a 40 mm cube apart. So each URDF exported from robosuite's MuJoCo model
(tools/export_builtin_urdfs.py) also carries the serial chains from its ``ee_link`` through the
gripper joints to one link per finger pad, at the pad box's centre with the box as its collision
geometry, and the registry entry names them (``gripper.pads``).
:func:`xembody.robots.pads.pad_gap` then computes the gap by URDF forward kinematics of the
recorded gripper joints.

The registry's ``width_range`` of such a gripper is the pad gap's range over that sweep, from
fully closed up to the wider of fully open by the actuator and robosuite's reset pose of the
fingers (:func:`pad_gripper`). tools/export_builtin_urdfs.py calls :func:`pad_gripper` for every
arm it exports, so regenerating the built-ins is that one command; this tool re-grafts the pads
onto arm URDFs it wrote, or checks them::

    python tools/export_gripper_pads.py            # all robosuite built-ins except panda
    python tools/export_gripper_pads.py ur5e --check-only

It prints, per robot, the largest difference between the URDF pad gap and the simulator's own pad
geometry (:meth:`SimReference.pad_width`) over a slow free closing sweep.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from xembody._atomic import atomic_write_text  # noqa: E402
from xembody.robots.config import PadLink, RobotConfig  # noqa: E402
from xembody.sim.reference import ROBOSUITE_ROBOTS  # noqa: E402

#: the robosuite built-ins whose URDF xembody exports (panda keeps example-robot-data's URDF: its
#: fingers are prismatic, so its linear qpos -> width map is exact)
ROBOTS = {k: v for k, v in ROBOSUITE_ROBOTS.items() if k != "panda"}
LINK_PREFIX = "gripper_"
MARK = "finger-pad chains"
#: Largest |URDF pad gap - simulator pad width| (m) over the closing sweep that passes.
PAD_TOL = 1e-3


def _geom_frame(sim, geom: int) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """Pose (position, rotation) of box ``geom`` in its body's frame."""
    m, d = sim.model, sim.data
    body = int(m.geom_bodyid[geom])
    R_body = d.xmat[body].reshape(3, 3)
    return R_body.T @ (d.geom_xpos[geom] - d.xpos[body]), R_body.T @ d.geom_xmat[geom].reshape(3, 3)


def graft(config: RobotConfig, robot: str) -> tuple[str, list[dict]]:
    """The text of ``config``'s arm URDF with the pad chains of robosuite ``robot`` appended, and
    the pads (``side``, ``link``, ``joints``) in robosuite's left/right naming."""
    import mujoco

    from xembody.sim.mjcf_export import export_serial_urdf, matrix_to_rpy
    from xembody.sim.reference import GRIPPER_PREFIX, sim_reference

    name = config.name
    sim = sim_reference(robot)
    sim.gripper_geometry(sim.init_qpos)  # poses the fingers open at the home pose
    mujoco.mj_kinematics(sim.model, sim.data)
    m = sim.model
    tree = ET.parse(config.urdf_path)
    root = tree.getroot()
    n_arm = len(root)
    have_links = {el.get("name") for el in root.findall("link")}
    have_joints = {el.get("name") for el in root.findall("joint")}
    pads: list[dict] = []
    for side, geoms in (("left", sim._left_pads), ("right", sim._right_pads)):
        for g in geoms:
            body = str(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])))
            chain = export_serial_urdf(
                m, sim.ee_body, body, robot_name=name, strip_prefix=GRIPPER_PREFIX
            )
            sub = ET.fromstring(chain.urdf)

            def rename(link: str, root_link: str = chain.base_link) -> str:
                return config.ee_link if link == root_link else LINK_PREFIX + link

            for el in sub.findall("link"):
                new = rename(str(el.get("name")))
                if new not in have_links:
                    root.append(ET.Element("link", name=new))
                    have_links.add(new)
            for el in sub.findall("joint"):
                jname = str(el.get("name"))
                if el.get("type") == "fixed":
                    jname = LINK_PREFIX + jname
                if jname in have_joints:
                    continue
                el.set("name", jname)
                for tag in ("parent", "child"):
                    sub_el = el.find(tag)
                    assert sub_el is not None
                    sub_el.set("link", rename(str(sub_el.get("link"))))
                root.append(el)
                have_joints.add(jname)
            geom_name = str(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)).removeprefix(
                GRIPPER_PREFIX
            )
            if int(m.geom_type[g]) != int(mujoco.mjtGeom.mjGEOM_BOX):
                raise SystemExit(f"{name}: pad geom {geom_name!r} is not a box")
            face = f"{LINK_PREFIX}{geom_name}"
            p_geom, R_geom = _geom_frame(sim, g)
            joint = ET.Element("joint", name=f"{face}_fixed", type="fixed")
            ET.SubElement(joint, "parent", link=rename(chain.ee_link))
            ET.SubElement(joint, "child", link=face)
            ET.SubElement(
                joint,
                "origin",
                xyz=" ".join(format(v, ".17g") for v in p_geom),
                rpy=" ".join(format(v, ".17g") for v in matrix_to_rpy(R_geom)),
            )
            link = ET.Element("link", name=face)
            geometry = ET.SubElement(ET.SubElement(link, "collision"), "geometry")
            size = " ".join(format(2 * v, ".17g") for v in m.geom_size[g])
            ET.SubElement(geometry, "box", size=size)
            root.append(link)
            root.append(joint)
            pads.append({"side": side, "link": face, "joints": list(chain.joint_names)})
    # the arm part stays byte for byte as tools/export_builtin_urdfs.py wrote it (its staleness
    # test compares it); the pad chains follow MARK, just before </robot>
    added = root[n_arm:]
    for el in added:
        ET.indent(el, "  ", level=1)
    block = "".join("  " + ET.tostring(el, encoding="unicode").strip() + "\n" for el in added)
    text = config.urdf_path.read_text(encoding="utf-8")
    end = text.rindex("</robot>")
    return text[:end] + f"  <!-- {MARK}: tools/export_gripper_pads.py -->\n" + block + text[
        end:
    ], pads


def _with_pads(config: RobotConfig, pads: list[dict]) -> RobotConfig:
    links = tuple(PadLink(p["side"], p["link"], tuple(p["joints"])) for p in pads)
    return dataclasses.replace(config, gripper=dataclasses.replace(config.gripper, pads=links))


def _oriented(config: RobotConfig, robot: str, pads: list[dict]) -> list[dict]:
    """``pads`` with ``left`` = the pads on the TCP's -y side (open gap positive), as pad_gap needs.

    robosuite's left/right finger names do not follow the TCP's y axis on every robot (Jaco,
    Sawyer): swap the sides when the open gap comes out non-positive. ``config.urdf_path`` is
    the URDF with the pad chains.
    """
    from xembody.robots.pads import pad_gap
    from xembody.sim.reference import sim_reference

    sim = sim_reference(robot)
    open_q = sim.open_gripper_qpos()
    for candidate in (
        pads,
        [{**p, "side": {"left": "right", "right": "left"}[p["side"]]} for p in pads],
    ):
        if float(pad_gap(_with_pads(config, candidate), open_q[None])[0]) > 0:
            return candidate
    raise SystemExit(f"{config.name}: the pads give no open gap with either side assignment")


def _reset_gap(config: RobotConfig, robot: str) -> float:
    """The pad gap (m) at robosuite's reset positions of the gripper joints."""
    from xembody.robots.pads import pad_gap
    from xembody.sim.reference import sim_reference

    sim = sim_reference(robot)
    q0 = np.asarray(sim.gripper_model.init_qpos, dtype=np.float64)
    return float(pad_gap(config, q0[None])[0])


def check(config: RobotConfig, robot: str) -> tuple[float, tuple[float, float]]:
    """(largest |URDF pad gap - simulator pad width| (m) over a slow free closing sweep, the
    (min, max) gap of the sweep) for ``config`` (an entry with pads) on robosuite ``robot``."""
    import mujoco

    from xembody.robots.pads import pad_gap
    from xembody.sim.reference import sim_reference, tcp_axes_from_geometry

    name = config.name
    sim = sim_reference(robot)
    axes = tcp_axes_from_geometry(sim.gripper_geometry(sim.init_qpos))
    g = sim.gripper_model
    cls = type(g)
    g.__class__ = type(cls.__name__, (cls,), {"speed": property(lambda _: 0.01)})
    env = sim.env
    env.reset()
    start, end = sim._gripper_action
    action = np.zeros(env.action_dim)
    q, widths = [], []
    for cmd in (-1.0, 1.0):
        action[start:end] = cmd
        for _ in range(220):
            env.step(action)
            sd = env.sim.data._data
            sim.data.qpos[:] = sd.qpos
            mujoco.mj_kinematics(sim.model, sim.data)
            q.append(np.array(sd.qpos[sim._gripper_qadr]))
            widths.append(sim.pad_width(axes.closing_site))
    g.__class__ = cls
    env.reset()
    gap = pad_gap(config, np.stack(q))
    err = np.abs(gap - np.array(widths))
    print(
        f"{name}: {len(q)} states, sim pad width {min(widths) * 1e3:.1f}..{max(widths) * 1e3:.1f} "
        f"mm, URDF pad gap {gap.min() * 1e3:.1f}..{gap.max() * 1e3:.1f} mm, max |diff| "
        f"{err.max() * 1e3:.3f} mm"
    )
    return float(err.max()), (float(gap.min()), float(gap.max()))


def pad_gripper(config: RobotConfig, robot: str) -> RobotConfig:
    """``config`` (an arm entry whose URDF ``config.urdf_path`` holds the arm chain only) with the
    finger pads of robosuite ``robot``: the pad chains are appended to that URDF file, and the
    gripper gets its ``pads`` and the ``width_range`` of the pad gap (fully closed .. the wider of
    fully open by the actuator and robosuite's reset pose of the fingers: sawyer's reset is wider
    than its open). Raises ``SystemExit`` when the URDF already has pads or the pad gap disagrees
    with the simulator by more than :data:`PAD_TOL`."""
    path = config.urdf_path
    if MARK in path.read_text(encoding="utf-8"):
        raise SystemExit(f"{config.name}: {path} already has {MARK}; re-export the arm first")
    text, pads = graft(config, robot)
    atomic_write_text(path, text)
    config = _with_pads(config, _oriented(config, robot, pads))
    err, (lo, hi) = check(config, robot)
    if err >= PAD_TOL:
        raise SystemExit(
            f"{config.name}: URDF pad gap differs from the simulator's pads by {err * 1e3:.3f} mm"
        )
    hi = max(hi, _reset_gap(config, robot))
    gripper = dataclasses.replace(config.gripper, width_range=(round(lo, 6), round(hi, 6)))
    return dataclasses.replace(config, gripper=gripper)


def main(argv: list[str] | None = None) -> int:
    from xembody.robots.registry import BUILTIN_REGISTRY, read_registry_file, registry_to_json

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("robots", nargs="*", default=list(ROBOTS))
    p.add_argument("--check-only", action="store_true")
    args = p.parse_args(argv)
    configs = read_registry_file(BUILTIN_REGISTRY)
    if args.check_only:
        worst = max(check(configs[name], ROBOTS[name])[0] for name in args.robots)
        return 0 if worst < PAD_TOL else 1
    for name in args.robots:
        configs[name] = pad_gripper(configs[name], ROBOTS[name])
        print(f"{name}: {len(configs[name].gripper.pads)} pad links -> {configs[name].urdf_path}")
    atomic_write_text(BUILTIN_REGISTRY, registry_to_json(configs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
