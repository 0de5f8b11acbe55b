"""Regenerate the built-in robots: exported URDFs and their registry entries, measured in the sim.

    .venv/bin/python tools/export_builtin_urdfs.py [--only NAME ...] [--dry-run]

For each of the seven robosuite arms (``panda, ur5e, kinova3, iiwa, jaco, sawyer, xarm7``):

1. build the robot in robosuite (``SimReference``: a ``Lift`` env, default mount and gripper);
2. URDF: panda uses example-robot-data's ``panda.urdf``; every other arm's chain
   ``robot0_base -> robot0_right_hand`` is exported from the compiled MuJoCo model to
   ``xembody/robots/urdf/<name>.urdf`` (joint/link names = MuJoCo names minus ``robot0_``);
3. ``T_canonical_urdfbase``: the sim pose of the body that the URDF base link stands for, in the
   canonical frame measured by ``SimReference``;
4. ``T_ee_tcp``: URDF FK at the robosuite default pose, composed with the grip site pose there and
   the TCP axes derived from the finger pads (``tcp_axes_from_geometry``);
5. the chain read as a registration reads it (:func:`xembody.robots.register.build_config`: URDF
   validated, joints walked base -> ee, action mask), with the joint limits from ``jnt_range``
   (``UNLIMITED_RANGE`` where MuJoCo leaves a joint unlimited);
6. gripper: joints (MuJoCo names minus ``gripper0_right_``) and the first joint's position with
   the gripper driven fully open and fully closed (:meth:`SimReference.measure_gripper_range`);
   the width range is the finger-pad opening there (panda), or, for the linkage grippers of the
   other arms, the finger-pad chains are appended to the URDF and the registry's ``pads`` and
   ``width_range`` come from their gap (``pad_gripper`` of tools/export_gripper_pads.py);
7. workspace: the largest axis-aligned box over the table, from the table top up
   ``WORKSPACE_HEIGHT``, in which URDF IK (joint limits respected, collisions not checked)
   reaches every point of a grid with the TCP pointing straight down (180 deg about x):
   :func:`xembody.robots.workspace.reachable_box`.

Then the entries are written into ``xembody/embodiment_registry.json`` with ``registry_to_json``
(other entries in the file are kept); ``--dry-run`` prints that file instead and writes the URDFs
to a temporary folder. Run ``xembody robots check --all`` afterwards. The closed position of the
Robotiq 2F-85 (ur5e, kinova3) settles where the fingers press on each other and depends on the
linear-algebra kernel the controller's arithmetic runs on, so that one number can differ between
machines; everything else regenerates as committed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from xembody._atomic import atomic_write_text  # noqa: E402
from xembody.robots.config import (  # noqa: E402
    GripperConfig,
    RobotConfig,
    SimulatorSpec,
    resolve_urdf,
)
from xembody.robots.registry import (  # noqa: E402
    BUILTIN_REGISTRY,
    parse_registry_text,
    registry_to_json,
)
from xembody.robots.transforms import Transform  # noqa: E402
from xembody.robots.workspace import reachable_box  # noqa: E402

if TYPE_CHECKING:
    from xembody.sim.fetch_reference import FetchSimReference
    from xembody.sim.readings import TCPAxes
    from xembody.sim.reference import SimReference

URDF_DIR = ROOT / "xembody" / "robots" / "urdf"
#: Range written for joints that MuJoCo leaves unlimited (continuous joints): two full turns.
UNLIMITED_RANGE = (-2.0 * math.pi, 2.0 * math.pi)
CONTROL_HZ = 20.0

#: Built-ins whose URDF comes from a public package: (urdf, base_link, ee_link, sim body of the
#: base link). The others are exported from the MuJoCo model.
PUBLIC_URDFS = {
    "panda": (
        "package:example-robot-data/panda_description/urdf/panda.urdf",
        "panda_link0",
        "panda_hand",
        "robot0_link0",
    ),
}
DESCRIPTIONS = {
    "panda": "Franka Emika Panda (7-DoF) with the Franka hand",
    "ur5e": "Universal Robots UR5e (6-DoF) with a Robotiq 2F-85 gripper",
    "kinova3": "Kinova Gen3 (7-DoF) with a Robotiq 2F-85 gripper",
    "iiwa": "KUKA LBR iiwa 7 (7-DoF) with a Robotiq 2F-140 gripper",
    "jaco": "Kinova Jaco (7-DoF) with the Jaco three-finger gripper",
    "sawyer": "Rethink Robotics Sawyer (7-DoF) with the Rethink electric parallel gripper",
    "xarm7": "UFactory xArm 7 (7-DoF) with the xArm gripper",
}


def arm_config(
    name: str,
    sim: SimReference | FetchSimReference,
    *,
    urdf: Path,
    base_link: str,
    ee_link: str,
    base_body: str,
    description: str,
) -> tuple[RobotConfig, TCPAxes]:
    """The arm part of a built-in's entry from its simulator reading ``sim`` and ``urdf`` (the
    chain ``base_link -> ee_link``), and the TCP axes: steps 3 to 5 of the module docstring.

    The chain is read as a registration reads it (:func:`xembody.robots.register.build_config`),
    ``T_canonical_urdfbase`` is the pose of ``base_body`` (the body the URDF base link stands
    for), the joint limits are the simulator's, and ``T_ee_tcp`` is the grip site with the TCP
    axes from the finger geometry at ``sim.init_qpos``, in the frame of the URDF's ``ee_link``
    there. The gripper and the workspace are placeholders the caller measures.
    """
    from xembody.robots.kinematics import Kinematics
    from xembody.robots.register import build_config
    from xembody.sim.readings import tcp_axes_from_geometry

    # base: the URDF base link's body, posed in the canonical frame (constant: before any joint)
    q_home = sim.init_qpos
    T_cu_all = sim.body_poses(np.stack([q_home, np.zeros_like(q_home)]), base_body)
    if not np.allclose(T_cu_all[0], T_cu_all[1], atol=1e-12):
        raise RuntimeError(f"{name}: body {base_body} moves with the arm joints")
    config, _, _ = build_config(
        name,
        urdf=urdf,
        ee_link=ee_link,
        base_link=base_link,
        gripper_width=(0.0, 1.0),  # a gripper (its action dim unmasked); measured by the caller
        base_transform=Transform.from_matrix(T_cu_all[0]),
        description=description,
    )
    arm_joints = sim.arm_joints
    if len(config.joint_names) != len(arm_joints):
        raise RuntimeError(
            f"{name}: URDF has {len(config.joint_names)} joints, sim {len(arm_joints)}"
        )
    limits = tuple(r if r is not None else UNLIMITED_RANGE for r in sim.joint_ranges())
    config = dataclasses.replace(config, joint_limits=limits)

    # TCP: grip site + axes from the finger pads, at the default pose
    geometry = sim.gripper_geometry(q_home)
    axes = tcp_axes_from_geometry(geometry)
    T_c_ee = Kinematics(config).fk(q_home)
    T_ee_tcp = Transform.from_matrix(np.linalg.inv(T_c_ee) @ geometry.site[0] @ axes.T_site_tcp)
    return dataclasses.replace(config, T_ee_tcp=T_ee_tcp), axes


def build_entry(name: str, robot: str, *, urdf_dir: Path) -> tuple[RobotConfig, dict]:
    """The registry entry of built-in ``name`` (robosuite ``robot``) and what was measured; an
    exported URDF is written to ``urdf_dir`` (its entry names ``package:xembody/robots/urdf/``)."""
    from export_gripper_pads import ROBOTS as PAD_ROBOTS
    from export_gripper_pads import pad_gripper

    from xembody.robots.kinematics import Kinematics
    from xembody.sim.mjcf_export import export_serial_urdf
    from xembody.sim.reference import BASE_BODY, GRIPPER_PREFIX, ROBOT_PREFIX, SimReference

    sim = SimReference(robot)
    info: dict = {"robot": robot, "gripper": sim.gripper, "base_frame": sim.base_frame_check}
    if name in PUBLIC_URDFS:
        urdf_ref, base_link, ee_link, sim_base_body = PUBLIC_URDFS[name]
        urdf_path = resolve_urdf(urdf_ref)
    else:
        import mujoco

        exported = export_serial_urdf(
            sim.model,
            BASE_BODY,
            sim.ee_body,
            robot_name=name,
            strip_prefix=ROBOT_PREFIX,
            comment=(
                f"Generated by tools/export_builtin_urdfs.py from robosuite "
                f"{_robosuite_version()} {robot} (MuJoCo {mujoco.__version__}); kinematics only. "
                "Do not edit: regenerate."
            ),
        )
        if exported.mj_joint_names != sim.arm_joints:
            raise RuntimeError(f"{name}: exported joints {exported.mj_joint_names} != sim arm")
        urdf_ref = f"package:xembody/robots/urdf/{name}.urdf"
        base_link, ee_link, sim_base_body = exported.base_link, exported.ee_link, BASE_BODY
        urdf_dir.mkdir(parents=True, exist_ok=True)
        urdf_path = urdf_dir / f"{name}.urdf"
        atomic_write_text(urdf_path, exported.urdf)

    config, axes = arm_config(
        name,
        sim,
        urdf=urdf_path,
        base_link=base_link,
        ee_link=ee_link,
        base_body=sim_base_body,
        description=DESCRIPTIONS[name],
    )
    q_home = sim.init_qpos
    info["tcp_axes"] = axes

    # gripper: driven open and closed in the sim; linkage grippers: the finger-pad gap
    rng_ = sim.measure_gripper_range(axes.closing_site)
    info["gripper_range"] = rng_
    gripper = GripperConfig(
        type="parallel",
        joint_names=tuple(j.removeprefix(GRIPPER_PREFIX) for j in sim.gripper_joints),
        qpos_closed=round(rng_.qpos_closed, 6),
        qpos_open=round(rng_.qpos_open, 6),
        width_range=(round(rng_.width_closed, 6), round(rng_.width_open, 6)),
    )
    config = dataclasses.replace(config, gripper=gripper)

    # workspace over the table
    env = sim.env
    Tc = sim.T_world_canonical
    centre = Tc[:3, :3].T @ (np.asarray(env.table_offset, dtype=float) - Tc[:3, 3])
    half = np.asarray(env.table_full_size, dtype=float) / 2
    table_x = (centre[0] - half[0], centre[0] + half[0])
    table_y = (centre[1] - half[1], centre[1] + half[1])
    info["table"] = {"x": table_x, "y": table_y, "z_top": float(centre[2])}
    workspace, info["reachable_fraction"] = reachable_box(
        Kinematics(config), table_x, table_y, float(centre[2]), q_home, seed=0
    )
    sim.close()
    if name in PAD_ROBOTS:
        config = pad_gripper(config, PAD_ROBOTS[name])
    config = dataclasses.replace(
        config,
        urdf=urdf_ref,
        control_hz=CONTROL_HZ,
        workspace=workspace,
        simulator=SimulatorSpec(backend="robosuite", robot=robot, gripper=info["gripper"]),
    )
    return config, info


def _robosuite_version() -> str:
    from xembody.sim.runtime import import_robosuite

    return str(import_robosuite().__version__)


def _report(name: str, config: RobotConfig, info: dict) -> RobotConfig:
    """Print one line of what was measured for ``name``; return ``config``."""
    ax, gr, bf = info["tcp_axes"], info["gripper_range"], info["base_frame"]
    print(
        f"{name:8s} {info['robot']}+{info['gripper']}: base x/z vs canonical "
        f"{bf.base_x_angle_deg:.3f}/{bf.base_z_angle_deg:.3f} deg, table dir "
        f"{np.round(bf.table_direction, 3)}; TCP axes residual approach "
        f"{ax.approach_residual_deg:.2f} deg closing {ax.closing_residual_deg:.2f} deg; "
        f"gripper {gr.joint} open {gr.qpos_open:.4f} ({gr.width_open * 1e3:.1f} mm) closed "
        f"{gr.qpos_closed:.4f} ({gr.width_closed * 1e3:.1f} mm), width_range "
        f"{np.round(np.array(config.gripper.width_range) * 1e3, 1)} mm; workspace "
        f"{config.workspace} (grid reachable {info['reachable_fraction']:.0%})"
    )
    return config


def main(argv: list[str] | None = None) -> int:
    from xembody.sim.reference import ROBOSUITE_ROBOTS

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--only", nargs="*", choices=sorted(ROBOSUITE_ROBOTS), default=None)
    p.add_argument("--dry-run", action="store_true", help="print, write nothing")
    args = p.parse_args(argv)
    names = args.only or list(ROBOSUITE_ROBOTS)
    existing = json.loads(BUILTIN_REGISTRY.read_text(encoding="utf-8"))
    configs = dict(
        parse_registry_text(BUILTIN_REGISTRY.read_text(encoding="utf-8"), BUILTIN_REGISTRY)
    )
    if set(existing.get("embodiments", {})) != set(configs):
        raise RuntimeError("registry did not parse completely")
    with tempfile.TemporaryDirectory() as scratch:
        urdf_dir = Path(scratch) if args.dry_run else URDF_DIR
        for name in names:
            entry = build_entry(name, ROBOSUITE_ROBOTS[name], urdf_dir=urdf_dir)
            configs[name] = _report(name, *entry)
    text = registry_to_json(configs)
    if args.dry_run:
        sys.stdout.write(text)
        return 0
    atomic_write_text(BUILTIN_REGISTRY, text)
    print(f"wrote {BUILTIN_REGISTRY} ({len(configs)} entries) and {URDF_DIR}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
