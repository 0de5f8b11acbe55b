"""Test helpers for xembody.normalize: real robot configs and hypothesis strategies."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from xembody.normalize import rotvec_to_matrix
from xembody.robots import GripperConfig, RobotConfig, Transform


def panda_config() -> RobotConfig:
    """example-robot-data's Panda; TCP 10.34 cm beyond ``panda_hand`` (between the fingertips)."""
    return RobotConfig(
        name="panda_erd",
        urdf="package:example-robot-data/panda_description/urdf/panda.urdf",
        base_link="panda_link0",
        ee_link="panda_hand",
        joint_names=tuple(f"panda_joint{i}" for i in range(1, 8)),
        joint_limits=(
            (-2.8973, 2.8973),
            (-1.7628, 1.7628),
            (-2.8973, 2.8973),
            (-3.0718, -0.0698),
            (-2.8973, 2.8973),
            (-0.0175, 3.7525),
            (-2.8973, 2.8973),
        ),
        gripper=GripperConfig(
            type="parallel",
            joint_names=("panda_finger_joint1", "panda_finger_joint2"),
            qpos_closed=0.0,
            qpos_open=0.04,
            width_range=(0.0, 0.08),
        ),
        T_ee_tcp=Transform((0.0, 0.0, 0.1034)),
    )


def ur5_config() -> RobotConfig:
    """example-robot-data's UR5 with a made-up closing-positive gripper map (Robotiq-like).

    Its URDF ``base_link`` has x pointing away from the cable (180 deg about z from the
    canonical frame); the TCP is 15 cm out of ``tool0``, whose z already is the approach axis.
    """
    return RobotConfig(
        name="ur5_erd",
        urdf="package:example-robot-data/ur_description/urdf/ur5_robot.urdf",
        base_link="base_link",
        ee_link="tool0",
        joint_names=(
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint",
        ),
        joint_limits=((-6.2832, 6.2832),) * 2 + ((-3.1416, 3.1416),) + ((-6.2832, 6.2832),) * 3,
        gripper=GripperConfig(
            type="parallel",
            joint_names=("finger_joint",),
            qpos_closed=0.8,
            qpos_open=0.0,
            width_range=(0.0, 0.085),
        ),
        T_canonical_urdfbase=Transform((0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0)),
        T_ee_tcp=Transform((0.0, 0.0, 0.15)),
    )


@st.composite
def rotations(draw: st.DrawFn, n: int, max_angle: float = np.pi) -> np.ndarray:
    """``(n, 3, 3)`` rotation matrices with angles up to ``max_angle``."""
    axes = draw(hnp.arrays(np.float64, (n, 3), elements=st.floats(-1, 1)))
    axes = axes + np.array([1e-3, 0.0, 0.0])  # never all-zero
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    angles = draw(hnp.arrays(np.float64, (n, 1), elements=st.floats(0, max_angle)))
    return rotvec_to_matrix(axes * angles)


@st.composite
def pose_trajectories(draw: st.DrawFn, max_len: int = 40) -> np.ndarray:
    """``(T, 4, 4)`` TCP pose sequences: random walks with small or arbitrary rotation steps."""
    n = draw(st.integers(1, max_len))
    step = draw(st.sampled_from([0.05, 0.5, np.pi]))
    R0 = draw(rotations(1))[0]
    steps = draw(rotations(max(n - 1, 0), max_angle=step)) if n > 1 else np.zeros((0, 3, 3))
    R = [R0]
    for D in steps:
        R.append(D @ R[-1])
    p = draw(hnp.arrays(np.float64, (n, 3), elements=st.floats(-1.5, 1.5)))
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = np.stack(R)
    T[:, :3, 3] = p
    return T
