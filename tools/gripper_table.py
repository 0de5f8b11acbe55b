"""The registered robots' grippers, as docs/simulate.md shows them: each example-robot-data arm
registered with ``--simulate`` (a temporary registry), its gripper kind, the gap range measured in
the simulator and what ``xembody robots check`` measured driving it, and its expert's success on
the task it reaches. Writes a ``{"columns", "rows"}`` table for ``xembody results record``::

    python tools/gripper_table.py --out out/gripper-table.json [--seeds 10] [--robots z1_jaw ...]
"""

from __future__ import annotations

import argparse
import json
import os
import sysconfig
import tempfile
from pathlib import Path
from typing import Any

ERD = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"

#: name -> (URDF under example-robot-data, register keyword arguments (``no_mimic``: its
#: ``<mimic>`` elements removed), the task it reaches)
ROBOTS: dict[str, tuple[str, dict[str, Any], str]] = {
    "panda_urdf": (
        "panda_description/urdf/panda.urdf",
        {"ee_link": "panda_link8", "gripper": "parallel"},
        "Lift",
    ),
    "panda_fingers": (
        "panda_description/urdf/panda.urdf",
        {
            "ee_link": "panda_hand",
            "gripper": "urdf",
            "gripper_joints": ("panda_finger_joint1",),
            "tcp_offset": (0.0, 0.0, 0.1034),
        },
        "Lift",
    ),
    "panda_two_servos": (
        "panda_description/urdf/panda.urdf",
        {
            "ee_link": "panda_hand",
            "gripper": "urdf",
            "gripper_joints": ("panda_finger_joint1", "panda_finger_joint2"),
            "tcp_offset": (0.0, 0.0, 0.1034),
            "no_mimic": True,
        },
        "Lift",
    ),
    "z1": ("z1_description/urdf/z1.urdf", {"ee_link": "link06", "gripper": "parallel"}, "LiftNear"),
    "z1_jaw": (
        "z1_description/urdf/z1.urdf",
        {
            "ee_link": "link06",
            "gripper": "urdf",
            "gripper_joints": ("jointGripper",),
            "gripper_qpos": (0.0, -1.0),
            "tcp_offset": (0.185, 0.0, 0.018),
        },
        "LiftNear",
    ),
    "so101_jaw": (
        "so_arm_description/urdf/so101.urdf",
        {
            "ee_link": "gripper_frame_link",
            "gripper": "urdf",
            "gripper_joints": ("gripper",),
            "gripper_qpos": (-0.17, 0.8),
            "tcp_offset": (-0.025, 0.0, -0.012),
        },
        "LiftLow",
    ),
}

COLUMNS = [
    "robot",
    "URDF (example-robot-data)",
    "gripper",
    "gap range in sim (mm)",
    "open / closed (mm)",
    "on the 42 mm cube (mm)",
    "5 cm lift: cube rose (mm)",
    "jaws from the TCP (mm)",
    "check",
    "expert",
]


def _urdf(path: str, no_mimic: bool, tmp: Path) -> Path:
    """The URDF, or a copy without its ``<mimic>`` elements (independently actuated fingers)."""
    urdf = ERD / path
    if not no_mimic:
        return urdf
    import re

    text = urdf.read_text().replace("package://example-robot-data/robots/", f"{ERD}/")
    out = tmp / f"{urdf.stem}_no_mimic.urdf"
    out.write_text(re.sub(r"<mimic[^>]*/>", "", text))
    return out


def row(name: str, seeds: int, tmp: Path) -> list[str]:
    from xembody.robots.transforms import Transform
    from xembody.sim.gripper_drive import drive_gripper
    from xembody.sim.register import register_simulated_robot

    path, kw, task = ROBOTS[name]
    kw = dict(kw)
    urdf = _urdf(path, bool(kw.pop("no_mimic", False)), tmp)
    if "tcp_offset" in kw:
        kw["tcp_offset"] = Transform(kw["tcp_offset"])
    config = register_simulated_robot(name, urdf=urdf, **kw).config
    d = drive_gripper(config, task=task)
    wins = expert_wins(name, task, seeds)

    def mm(v: float) -> str:
        return "-" if v != v else f"{v * 1e3:.1f}"

    lo, hi = d.registered
    return [
        name, path, d.kind, f"{lo * 1e3:.1f}-{hi * 1e3:.1f}",
        f"{mm(d.open_gap)} / {mm(d.closed_gap)}", mm(d.held_gap), mm(d.rise),
        f"{mm(d.clearance[0])} / {mm(d.clearance[1])}", "PASS" if d.passed else "FAIL",
        f"{task} {wins}/{seeds}",
    ]  # fmt: skip


def expert_wins(robot: str, task: str, seeds: int) -> int:
    import xembody.envs as envs
    from xembody.envs.experts import expert_wins as wins

    env = envs.make(task, robot, obs_mode="lowdim")
    try:
        return wins(env, seeds)
    finally:
        env.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=list(ROBOTS))
    args = parser.parse_args()
    from xembody._atomic import atomic_write_text

    with tempfile.TemporaryDirectory() as tmp:
        os.environ["XEMBODY_REGISTRY"] = str(Path(tmp) / "registry.json")
        rows = []
        for name in args.robots:
            rows.append(row(name, args.seeds, Path(tmp)))
            print(" | ".join(rows[-1]), flush=True)
    atomic_write_text(args.out, json.dumps({"columns": COLUMNS, "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
