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
5. joint limits from ``jnt_range`` (``UNLIMITED_RANGE`` where MuJoCo leaves a joint unlimited);
6. gripper: joints (MuJoCo names minus ``gripper0_right_``), the first joint's position and the
   finger-pad opening measured with the gripper driven fully open and fully closed;
7. workspace: the largest axis-aligned box over the table, from the table top up
   ``WORKSPACE_HEIGHT``, in which URDF IK (joint limits respected, collisions not checked)
   reaches every point of a grid with the TCP pointing straight down (180 deg about x).

Then the entries are written into ``xembody/embodiment_registry.json`` with ``registry_to_json``
(other entries in the file are kept). Run ``xembody robots check --all`` afterwards.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from xembody.robots.config import GripperConfig, RobotConfig, SimulatorSpec  # noqa: E402
from xembody.robots.registry import (  # noqa: E402
    BUILTIN_REGISTRY,
    parse_registry_text,
    registry_to_json,
)
from xembody.robots.transforms import Transform  # noqa: E402

URDF_DIR = ROOT / "xembody" / "robots" / "urdf"
#: Range written for joints that MuJoCo leaves unlimited (continuous joints): two full turns.
UNLIMITED_RANGE = (-2.0 * math.pi, 2.0 * math.pi)
#: Height of the workspace box above the table top, metres.
WORKSPACE_HEIGHT = 0.4
#: Grid points per axis searched for the workspace box.
WORKSPACE_GRID = (9, 9, 5)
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


def _chain_joint_names(urdf: Path, base_link: str, ee_link: str) -> tuple[str, ...]:
    import pytorch_kinematics as pk

    with contextlib.redirect_stderr(io.StringIO()):
        chain = pk.build_serial_chain_from_urdf(urdf.read_bytes(), ee_link, base_link)
    return tuple(chain.get_joint_parameter_names())


def _workspace(kin, table: dict, q_home: np.ndarray, rng: np.random.Generator):  # type: ignore[no-untyped-def]
    """Largest all-reachable grid box above the table (canonical frame); see module doc."""
    (x0, x1), (y0, y1), z0 = table["x"], table["y"], table["z_top"]
    nx, ny, nz = WORKSPACE_GRID
    xs, ys = np.linspace(x0, x1, nx), np.linspace(y0, y1, ny)
    zs = np.linspace(z0, z0 + WORKSPACE_HEIGHT, nz)
    pts = np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), axis=-1).reshape(-1, 3)
    T = np.tile(np.diag([1.0, -1.0, -1.0, 1.0]), (len(pts), 1, 1))  # 180 deg about x
    T[:, :3, 3] = pts
    reach = np.zeros(len(pts), dtype=bool)
    seeds = [q_home] + [rng.uniform(kin.lower, kin.upper) for _ in range(5)]
    for seed in seeds:
        todo = np.flatnonzero(~reach)
        if todo.size == 0:
            break
        res = kin.ik(T[todo], seed, max_iters=200, tol_pos=1e-4, tol_rot=1e-3)
        reach[todo[res.converged]] = True
    ok = reach.reshape(nx, ny, nz)
    column = ok.all(axis=2)  # (nx, ny): reachable from the table top up to WORKSPACE_HEIGHT
    best, best_box = -1.0, None
    for i0, i1 in itertools.combinations_with_replacement(range(nx), 2):
        for j0, j1 in itertools.combinations_with_replacement(range(ny), 2):
            area = (xs[i1] - xs[i0]) * (ys[j1] - ys[j0])
            if area > best and column[i0 : i1 + 1, j0 : j1 + 1].all():
                best, best_box = area, (i0, i1, j0, j1)
    if best_box is None or best <= 0:
        raise RuntimeError(f"no reachable box above the table ({int(reach.sum())} grid points)")
    i0, i1, j0, j1 = best_box
    box = ((xs[i0], xs[i1]), (ys[j0], ys[j1]), (zs[0], zs[-1]))
    return tuple((round(float(a), 4), round(float(b), 4)) for a, b in box), float(reach.mean())


def build_entry(name: str, robot: str, *, write_urdf: bool) -> tuple[RobotConfig, dict]:
    from xembody.robots.kinematics import Kinematics
    from xembody.sim.mjcf_export import export_serial_urdf
    from xembody.sim.reference import (
        BASE_BODY,
        GRIPPER_PREFIX,
        ROBOT_PREFIX,
        SimReference,
        tcp_axes_from_geometry,
    )

    sim = SimReference(robot)
    info: dict = {"robot": robot, "gripper": sim.gripper, "base_frame": sim.base_frame_check}
    sim_ranges = sim.joint_ranges()
    if name in PUBLIC_URDFS:
        urdf_ref, base_link, ee_link, sim_base_body = PUBLIC_URDFS[name]
        cfg0 = RobotConfig(
            name=name, urdf=urdf_ref, base_link=base_link, ee_link=ee_link,
            joint_names=("_",), joint_limits=((0.0, 0.0),),
        )  # fmt: skip
        joint_names = _chain_joint_names(cfg0.urdf_path, base_link, ee_link)
        urdf_path = cfg0.urdf_path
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
        joint_names = exported.joint_names
        if write_urdf:
            URDF_DIR.mkdir(parents=True, exist_ok=True)
            urdf_path = URDF_DIR / f"{name}.urdf"
            urdf_path.write_text(exported.urdf, encoding="utf-8")
        else:
            urdf_path = Path(tempfile.mkdtemp()) / f"{name}.urdf"
            urdf_path.write_text(exported.urdf, encoding="utf-8")
    if len(joint_names) != len(sim.arm_joints):
        raise RuntimeError(f"{name}: URDF has {len(joint_names)} joints, sim {len(sim.arm_joints)}")
    limits = tuple(r if r is not None else UNLIMITED_RANGE for r in sim_ranges)
    q_home = sim.init_qpos

    # base: the URDF base link's body, posed in the canonical frame (constant: before any joint)
    T_cu_all = sim.body_poses(np.stack([q_home, np.zeros_like(q_home)]), sim_base_body)
    if not np.allclose(T_cu_all[0], T_cu_all[1], atol=1e-12):
        raise RuntimeError(f"{name}: body {sim_base_body} moves with the arm joints")
    T_canonical_urdfbase = Transform.from_matrix(T_cu_all[0])

    # TCP: grip site + axes from the finger pads, at the default pose
    geometry = sim.gripper_geometry(q_home)
    axes = tcp_axes_from_geometry(geometry)
    T_site_tcp = np.eye(4)
    T_site_tcp[:3, :3] = axes.R_site_tcp
    probe = RobotConfig(
        name=name, urdf=str(urdf_path), base_link=base_link, ee_link=ee_link,
        joint_names=joint_names, joint_limits=limits, T_canonical_urdfbase=T_canonical_urdfbase,
    )  # fmt: skip
    T_c_ee = Kinematics(probe).fk(q_home)
    T_ee_tcp = Transform.from_matrix(np.linalg.inv(T_c_ee) @ geometry.site[0] @ T_site_tcp)
    info["tcp_axes"] = axes

    # gripper: driven open and closed in the sim
    rng_ = sim.measure_gripper_range(axes.closing_site)
    info["gripper_range"] = rng_
    gripper = GripperConfig(
        type="parallel",
        joint_names=tuple(j.removeprefix(GRIPPER_PREFIX) for j in sim.gripper_joints),
        qpos_closed=round(rng_.qpos_closed, 6),
        qpos_open=round(rng_.qpos_open, 6),
        width_range=(round(rng_.width_closed, 6), round(rng_.width_open, 6)),
    )

    # workspace over the table
    env = sim.env
    Tc = sim.T_world_canonical
    centre = Tc[:3, :3].T @ (np.asarray(env.table_offset, dtype=float) - Tc[:3, 3])
    half = np.asarray(env.table_full_size, dtype=float) / 2
    table = {
        "x": (centre[0] - half[0], centre[0] + half[0]),
        "y": (centre[1] - half[1], centre[1] + half[1]),
        "z_top": float(centre[2]),
    }
    cfg_ws = RobotConfig(
        name=name, urdf=str(urdf_path), base_link=base_link, ee_link=ee_link,
        joint_names=joint_names, joint_limits=limits, T_canonical_urdfbase=T_canonical_urdfbase,
        T_ee_tcp=T_ee_tcp,
    )  # fmt: skip
    workspace, frac = _workspace(Kinematics(cfg_ws), table, q_home, np.random.default_rng(0))
    info["table"] = table
    info["reachable_fraction"] = frac

    config = RobotConfig(
        name=name,
        urdf=urdf_ref,
        base_link=base_link,
        ee_link=ee_link,
        joint_names=joint_names,
        joint_limits=tuple((float(lo), float(hi)) for lo, hi in limits),
        gripper=gripper,
        T_canonical_urdfbase=T_canonical_urdfbase,
        T_ee_tcp=T_ee_tcp,
        control_hz=CONTROL_HZ,
        workspace=workspace,
        action_mask=(True,) * 7,
        simulator=SimulatorSpec(backend="robosuite", robot=robot, gripper=sim.gripper),
        description=DESCRIPTIONS[name],
    )
    sim.close()
    return config, info


def _robosuite_version() -> str:
    from xembody.sim.runtime import import_robosuite

    return str(import_robosuite().__version__)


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
    for name in names:
        config, info = build_entry(name, ROBOSUITE_ROBOTS[name], write_urdf=not args.dry_run)
        configs[name] = config
        ax, gr, bf = info["tcp_axes"], info["gripper_range"], info["base_frame"]
        print(
            f"{name:8s} {info['robot']}+{info['gripper']}: base x/z vs canonical "
            f"{bf.base_x_angle_deg:.3f}/{bf.base_z_angle_deg:.3f} deg, table dir "
            f"{np.round(bf.table_direction, 3)}; TCP axes residual approach "
            f"{ax.approach_residual_deg:.2f} deg closing {ax.closing_residual_deg:.2f} deg; "
            f"gripper {gr.joint} open {gr.qpos_open:.4f} ({gr.width_open * 1e3:.1f} mm) closed "
            f"{gr.qpos_closed:.4f} ({gr.width_closed * 1e3:.1f} mm); workspace "
            f"{config.workspace} (grid reachable {info['reachable_fraction']:.0%})"
        )
    text = registry_to_json(configs)
    if args.dry_run:
        print(text)
        return 0
    BUILTIN_REGISTRY.write_text(text, encoding="utf-8")
    print(f"wrote {BUILTIN_REGISTRY} ({len(configs)} entries) and {URDF_DIR}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
