"""The ``DatasetInfo.metadata`` of an ``xdemo`` build: conventions, bounds, statistics, quarantine.

Everything here is JSON-ready; TFDS writes it to ``metadata.json`` in the version directory and a
plain ``tfds.builder('xdemo/<config>', data_dir=...)`` reads it back as ``info.metadata``.
"""

from __future__ import annotations

from typing import Any

from xembody._version import __version__
from xembody.rlds.plan import BuildPlan

CONVENTIONS: dict[str, Any] = {
    "frames": "TCP poses in the canonical base frame: origin at the base mount, x forward, y left, "
    "z up; TCP between the fingertips, z along the approach, y along the closing direction",
    "state": {
        "dims": ["x", "y", "z", "qx", "qy", "qz", "qw", "gripper_width"],
        "units": "metres; unit quaternion xyzw with qw >= 0; finger gap in metres (0 = closed)",
        "source": "URDF forward kinematics of observation/joint_state (pytorch-kinematics)",
    },
    "action": {
        "dims": ["dx", "dy", "dz", "droll", "dpitch", "dyaw", "gripper"],
        "step": "action[t] = motion from step t to t+1; the last step is zero motion with the "
        "last gripper target",
        "gripper": "absolute target opening in [0, 1], 1 = open, 0 = closed (commanded)",
    },
    "images": "uint8 HxWx3, upright (row 0 = top); image = third-person, wrist_image = "
    "eye-in-hand (zeros when episode_metadata/has_wrist_image is false)",
    "flags": "is_first on the first step only, is_last on the last step only, is_terminal on the "
    "last step only when the episode ended by success or failure (not time limit)",
    "splits": "by collection session (sha256 of <robot>/<task>/session_<k>; see the card)",
    "raw_action": "robot-native command exactly as sent, variable length float64",
    "joint_state": "native joint positions, float64; in xdemo/all zero-padded to the largest "
    "registry DoF with observation/joint_state_mask",
}


def dataset_metadata(
    plan: BuildPlan, config_name: str, image_size: tuple[int, int]
) -> dict[str, Any]:
    """The metadata dict of one config's build."""
    from xembody.normalize.scaling import ActionScaler

    statistics = plan.statistics.to_dict() if plan.statistics is not None else None
    wrist: dict[str, bool] = {}
    instructions: dict[str, set[str]] = {}
    for ep in plan.episodes.values():
        wrist[ep.embodiment] = wrist.get(ep.embodiment, False) or ep.has_wrist_image
        instructions.setdefault(ep.task, set()).add(ep.instruction)
    return {
        "xembody_version": __version__,
        "config": config_name,
        "embodiments": list(plan.embodiments),
        "image_size": list(image_size),
        "action_bounds": ActionScaler().metadata(),
        "conventions": CONVENTIONS,
        "statistics": statistics,
        "wrist_camera": {name: wrist.get(name, False) for name in plan.embodiments},
        # DESIGN: one canonical instruction per task on every robot; more than one is a defect
        "instructions": {task: sorted(v) for task, v in sorted(instructions.items())},
        "splits": {name: len(keys) for name, keys in plan.splits.items()},
        "num_quarantined": len(plan.quarantine),
        "action_clipped_count": plan.clipped_count.tolist(),
        "action_outlier_count": plan.outlier_count.tolist(),
    }


__all__ = ["CONVENTIONS", "dataset_metadata"]
