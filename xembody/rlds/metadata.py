"""The ``DatasetInfo.metadata`` of an ``xdemo`` build: conventions, bounds, statistics, quarantine.

Everything here is JSON-ready; TFDS writes it to ``metadata.json`` in the version directory and a
plain ``tfds.builder('xdemo/<config>', data_dir=...)`` reads it back as ``info.metadata``.
"""

from __future__ import annotations

from typing import Any

from xembody._version import __version__
from xembody.normalize.rotations import Q_REF_XYZW
from xembody.rlds.plan import BuildPlan
from xembody.tasks import START_MODES

#: The state quaternion's sign reference (xyzw): gripper pointing down = 180 deg about canonical x.
Q_REF: list[float] = [float(v) for v in Q_REF_XYZW]

CONVENTIONS: dict[str, Any] = {
    "frames": "TCP poses in the canonical base frame: origin at the base mount, x forward, y left, "
    "z up; TCP between the fingertips, z along the approach, y along the closing direction",
    "state": {
        "dims": ["x", "y", "z", "qx", "qy", "qz", "qw", "gripper_width"],
        "units": "metres; unit quaternion xyzw, sign chosen so that q . q_ref >= 0; finger gap "
        "in metres (0 = closed)",
        "gripper_width": "gap between the finger pads along the TCP's y axis: URDF FK of every "
        "gripper joint for grippers whose registry entry names gripper.pads, else the linear "
        "map of the first gripper joint (prismatic fingers)",
        "quaternion_sign": {
            "rule": "q . q_ref >= 0 (hemisphere around the working orientation; exactly on the "
            "boundary qw >= 0 decides)",
            "q_ref_xyzw": Q_REF,
            "q_ref_meaning": "gripper pointing down, fingers closing along y: 180 deg about "
            "canonical x",
            "until_2_0_0": "qw >= 0",
        },
        "source": "T_canonical_tcp = T_canonical_urdfbase @ FK_urdf(q) @ T_ee_tcp from "
        "observation/joint_state by xembody.normalize.state.tcp_poses, i.e. "
        "xembody.robots.kinematics.Kinematics.fk (float64 numpy, folded URDF chain), stored "
        "as float32",
    },
    "action": {
        "dims": ["dx", "dy", "dz", "droll", "dpitch", "dyaw", "gripper"],
        "step": "action[t] = the motion executed from step t's observation: to step t+1, the last "
        "step's to episode_metadata/final_state (the pose its action reached); a source "
        "without that pose stores its first T-1 steps, observation T-1 being the final pose",
        "gripper": "commanded opening in [0, 1], 1 = open, 0 = closed, on one physical scale "
        "(opening = gap / 0.08 m); the xembody envs execute >= 0.5 as open to 80 mm (or the "
        "gripper's widest) and < 0.5 as fully closed",
    },
    "images": "uint8 HxWx3, upright (row 0 = top); image = third-person, wrist_image = "
    "eye-in-hand (zeros when episode_metadata/has_wrist_image is false)",
    "flags": "is_first on the first step only, is_last on the last step only, is_terminal on the "
    "last step only when the episode ended by success or failure (not time limit)",
    "splits": "by collection session (sha256 of <robot>/<task>/session_<k>; see the card)",
    "raw_action": "robot-native command as sent, float32, zero-padded to 16 columns "
    "(episode_metadata/raw_action_dim real ones)",
    "object_state": "task objects, 7 numbers each [x, y, z, qx, qy, qz, qw] in the canonical "
    "base frame, float32, zero-padded to 28 columns (episode_metadata/object_state_dim)",
    "joint_state": "native joint positions, float32; in xdemo/all zero-padded to the largest "
    "registry DoF with observation/joint_state_mask",
    "precision": "every float step feature is float32 (readable by dlimp/Octo/OpenVLA without "
    "TFDS decoding); the native float64 values stay in the recordings (file_path)",
    "start": "episode_metadata/start: 'canonical' = IK to the task's start TCP pose, 'native' = "
    "robosuite's initial joints",
    "statistics": "dataset_statistics.json: Octo/OpenVLA layout over the train split (mask = "
    "dimensions to normalize); xembody_statistics.json: per embodiment and pooled "
    "(commanded_mask = registry action_mask)",
}


def dataset_metadata(
    plan: BuildPlan,
    config_name: str,
    image_size: tuple[int, int],
    cameras: tuple[str, ...] = ("image", "wrist_image"),
    pooled: bool = False,
) -> dict[str, Any]:
    """The metadata dict of one config's build."""
    from xembody.normalize.scaling import ActionScaler
    from xembody.rlds.statistics import xembody_statistics_dict
    from xembody.rlds.version import XDEMO_VERSION

    statistics = xembody_statistics_dict(plan.statistics) if plan.statistics is not None else None
    wrist: dict[str, bool] = {}
    instructions: dict[str, set[str]] = {}
    for ep in plan.episodes.values():
        wrist[ep.embodiment] = wrist.get(ep.embodiment, False) or ep.has_wrist_image
        instructions.setdefault(ep.task, set()).add(ep.instruction)
    starts = sorted({ep.start for ep in plan.episodes.values()})
    return {
        "xembody_version": __version__,
        "dataset_version": XDEMO_VERSION,
        "config": config_name,
        "embodiments": list(plan.embodiments),
        "image_size": list(image_size) if cameras else None,
        "cameras": list(cameras),
        "q_ref_xyzw": Q_REF,
        "start_modes": starts,
        "start_modes_known": list(START_MODES),
        "action_bounds": ActionScaler().metadata(),
        "conventions": CONVENTIONS,
        "statistics": statistics,
        "wrist_camera": {name: wrist.get(name, False) for name in plan.embodiments},
        # docs/conventions.md: one canonical instruction per task on every robot; more is a defect
        "instructions": {task: sorted(v) for task, v in sorted(instructions.items())},
        "splits": {name: len(keys) for name, keys in plan.splits.items()},
        "split_views": {},  # set by the builder once the examples are written
        "num_quarantined": len(plan.quarantine),
        "action_clipped_count": plan.clipped_count.tolist(),
        "action_outlier_count": plan.outlier_count.tolist(),
    }


__all__ = ["CONVENTIONS", "Q_REF", "dataset_metadata"]
