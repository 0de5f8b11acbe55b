"""xembody.normalize: joint recordings -> the common 8-D state and 7-D SE(3) delta action.

Conventions are those of docs/conventions.md ("8-D state", "7-D common action"): TCP poses in the
canonical base frame, ``state = [x, y, z, qx, qy, qz, qw, gripper_width]`` (qw >= 0, metres),
``action = [dx, dy, dz, droll, dpitch, dyaw, gripper]`` with ``p[t+1] - p[t]``,
``R[t+1] R[t]^T`` as extrinsic xyz Euler angles (or a rotation vector) and the gripper as the target
opening in [0, 1] (1 = open); stored actions are scaled by 0.05 m / 0.5 rad per step.

Importing this package is light (numpy only): the joint-level functions import the kinematics
(torch) when first called.
"""

from xembody.normalize.actions import (
    actions_from_joints,
    actions_from_poses,
    integrate_actions,
    relative_rotations,
    states_and_actions_from_joints,
    states_and_actions_from_poses,
)
from xembody.normalize.gripper import (
    opening_to_qpos,
    opening_to_robosuite_command,
    opening_to_width,
    qpos_to_opening,
    qpos_to_width,
    robosuite_command_to_opening,
    width_to_opening,
    width_to_qpos,
)
from xembody.normalize.normalizer import Normalizer
from xembody.normalize.resample import Trajectory, check_timestamps, resample, resample_trajectory
from xembody.normalize.rotations import (
    canonical_quat_xyzw,
    matrix_to_rotvec,
    matrix_to_rpy,
    quat_conjugate,
    quat_multiply,
    quat_slerp,
    quat_to_rotvec,
    quat_to_rpy,
    rotvec_to_matrix,
    rotvec_to_quat,
    rpy_to_matrix,
)
from xembody.normalize.scaling import OUTLIER_THRESHOLD, ActionScaler, ScaleResult
from xembody.normalize.state import STATE_DIMS, state_from_joints, state_from_poses, tcp_poses
from xembody.normalize.statistics import (
    DatasetStatistics,
    EmbodimentStatistics,
    FeatureStatistics,
    RunningStatistics,
    StatisticsAccumulator,
)

__all__ = [
    "OUTLIER_THRESHOLD",
    "STATE_DIMS",
    "ActionScaler",
    "DatasetStatistics",
    "EmbodimentStatistics",
    "FeatureStatistics",
    "Normalizer",
    "RunningStatistics",
    "ScaleResult",
    "StatisticsAccumulator",
    "Trajectory",
    "actions_from_joints",
    "actions_from_poses",
    "canonical_quat_xyzw",
    "check_timestamps",
    "integrate_actions",
    "matrix_to_rotvec",
    "matrix_to_rpy",
    "opening_to_qpos",
    "opening_to_robosuite_command",
    "opening_to_width",
    "qpos_to_opening",
    "qpos_to_width",
    "quat_conjugate",
    "quat_multiply",
    "quat_slerp",
    "quat_to_rotvec",
    "quat_to_rpy",
    "relative_rotations",
    "resample",
    "resample_trajectory",
    "robosuite_command_to_opening",
    "rotvec_to_matrix",
    "rotvec_to_quat",
    "rpy_to_matrix",
    "state_from_joints",
    "state_from_poses",
    "states_and_actions_from_joints",
    "states_and_actions_from_poses",
    "tcp_poses",
    "width_to_opening",
    "width_to_qpos",
]
