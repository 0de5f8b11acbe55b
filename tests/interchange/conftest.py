"""Shared fixtures: a user registry holding robots that are not built in, registered with the
public API: the Unitree Z1 of example-robot-data (6 arm joints + one gripper joint; the robot the
tests record) and example-robot-data's 7-DoF Panda as ``panda7`` (never recorded: it makes
``xdemo/all`` pad ``joint_state`` to 7, whatever the built-ins are)."""

from __future__ import annotations

from pathlib import Path

import pytest

from xembody.robots.config import RobotConfig

ROBOT = "z1arm"
Z1_URDF = "z1_description/urdf/z1.urdf"


def example_robot_data(relative: str) -> Path:
    from xembody.robots.config import resolve_urdf

    return resolve_urdf(f"package:example-robot-data/{relative}")


@pytest.fixture(scope="session")
def z1_registry(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from xembody.robots.register import register_robot

    path = tmp_path_factory.mktemp("registry") / "registry.json"
    register_robot(
        ROBOT,
        urdf=example_robot_data(Z1_URDF),
        ee_link="gripperStator",
        gripper_joints=["jointGripper"],
        gripper_width=(0.0, 0.08),
        registry=path,
    )
    register_robot(
        "panda7",
        urdf=example_robot_data("panda_description/urdf/panda.urdf"),
        ee_link="panda_hand",
        gripper_joints=["panda_finger_joint1"],
        gripper_width=(0.0, 0.08),
        registry=path,
    )
    return path


@pytest.fixture(scope="session")
def z1(z1_registry: Path) -> RobotConfig:
    from xembody.robots.registry import load_registry

    return load_registry(z1_registry)[ROBOT]


@pytest.fixture(scope="session")
def audit_sim(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """Scripted robosuite episodes of the audit corpus's arms, recorded once per session
    (``audit.sim_recordings``): ``{arm: SimEpisode list}``, plus ``"panda-yaw"`` (rotations about
    the vertical only). ``XEMBODY_AUDIT_SIM_CACHE=DIR`` keeps them between sessions."""
    from audit.sim_recordings import cached_recordings

    return cached_recordings(tmp_path_factory.mktemp("audit-sim"))
