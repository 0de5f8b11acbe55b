"""Which registered robots the environments can build, and how (no simulator import).

A robot is simulated when its registry entry has ``simulator.backend == "robosuite"``, or
``"mujoco_urdf"`` (a registered URDF, made a robosuite robot by :mod:`xembody.sim.urdf_robot`). The seven
built-in arms are always available under the robosuite names below (used for the Gymnasium ids,
``xembody/<Task>-<Robot>-v0``), also before their registry entries exist.
"""

from __future__ import annotations

from dataclasses import dataclass

from xembody.errors import UnknownEmbodimentError, closest
from xembody.robots.config import RobotConfig, SimulatorSpec
from xembody.sim.reference import ROBOSUITE_ROBOTS

#: Built-in registry key -> robosuite robot name (also the ``<Robot>`` part of the env ids): the
#: robots package's table (:data:`xembody.sim.reference.ROBOSUITE_ROBOTS`).
BUILTIN_SIM_ROBOTS: dict[str, str] = ROBOSUITE_ROBOTS


@dataclass(frozen=True)
class SimRobot:
    """A robot resolved for simulation: registry key, robosuite names and its config (if any)."""

    name: str
    robosuite_robot: str
    robosuite_gripper: str
    config: RobotConfig | None


def require_backend(config: RobotConfig, backend: str) -> SimulatorSpec:
    """``config.simulator``, which must name ``backend``; else an error naming the field."""
    sim = config.simulator
    if sim is None or sim.backend != backend:
        found = "no simulator" if sim is None else f"backend {sim.backend!r}"
        raise UnknownEmbodimentError(
            f"robot {config.name!r}: registry field 'simulator.backend' must be {backend!r} to "
            f"build this environment, found {found}"
        )
    return sim


def resolve_robot(robot: str, registry: str | None = None) -> SimRobot:
    """Resolve a registry key (``"panda"``) or robosuite name (``"Panda"``) to a :class:`SimRobot`."""
    from xembody.robots.registry import load_registry

    reg = load_registry(registry)
    names = set(reg)  # (the Registry raises its own error on a missing key)
    by_sim = {v.lower(): k for k, v in BUILTIN_SIM_ROBOTS.items()}
    key = robot if robot in names or robot in BUILTIN_SIM_ROBOTS else by_sim.get(robot.lower(), "")
    if not key:
        key = robot.lower() if robot.lower() in names else ""
    if key in names:
        config = reg[key]
        if config.simulator is not None and config.simulator.backend == "mujoco_urdf":
            from xembody.sim.urdf_robot import (
                register_urdf_robot,  # a robosuite robot from then on
            )

            return SimRobot(key, *register_urdf_robot(config), config)
        sim = require_backend(config, "robosuite")
        return SimRobot(key, sim.robot, sim.gripper or "default", config)
    if key in BUILTIN_SIM_ROBOTS:
        return SimRobot(key, BUILTIN_SIM_ROBOTS[key], "default", None)
    valid = sorted(names | set(BUILTIN_SIM_ROBOTS))
    raise UnknownEmbodimentError(
        f"robot: expected a registered robot, one of {valid}, found {robot!r}{closest(robot, valid)}"
    )
