"""Robots: per-robot URDF configs, forward/inverse kinematics and the embodiment registry."""

from xembody.robots.config import ACTION_DIMS, GripperConfig, RobotConfig, SimulatorSpec
from xembody.robots.registry import (
    BUILTIN_REGISTRY,
    Registry,
    get_robot,
    load_registry,
    read_registry_file,
    registry_to_json,
)
from xembody.robots.transforms import Transform, matrix_to_quat_xyzw, quat_xyzw_to_matrix

__all__ = [
    "ACTION_DIMS",
    "BUILTIN_REGISTRY",
    "GripperConfig",
    "Registry",
    "RobotConfig",
    "SimulatorSpec",
    "Transform",
    "get_robot",
    "load_registry",
    "matrix_to_quat_xyzw",
    "quat_xyzw_to_matrix",
    "read_registry_file",
    "registry_to_json",
]
