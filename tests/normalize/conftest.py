"""Shared fixtures: real robot configs on example-robot-data URDFs (Panda, UR5)."""

from __future__ import annotations

import pytest

from normalize.normalize_helpers import panda_config, ur5_config
from xembody.robots import RobotConfig


@pytest.fixture(scope="session")
def panda() -> RobotConfig:
    return panda_config()


@pytest.fixture(scope="session")
def ur5() -> RobotConfig:
    return ur5_config()
