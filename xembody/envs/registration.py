"""Gymnasium ids ``xembody/<Task>-<Robot>-v0`` for every robosuite task x built-in robot that
reaches it.

Registration uses a string entry point, so importing :mod:`xembody.envs` does not import robosuite.
"""

from __future__ import annotations

from xembody.envs.robots import BUILTIN_SIM_ROBOTS
from xembody.tasks import robosuite_tasks

ENTRY_POINT = "xembody.envs.env:XEmbodyEnv"


def env_id(task: str, robot: str) -> str:
    """The Gymnasium id of ``task`` on the built-in ``robot`` (registry key or robosuite name)."""
    sim = BUILTIN_SIM_ROBOTS.get(robot, robot)
    return f"xembody/{task}-{sim}-v0"


def _pairs() -> list[tuple[str, str]]:
    """(task, built-in robot), task-major, without the arms a task lists as unreachable."""
    tasks = robosuite_tasks()
    return [(t, r) for t in tasks for r in BUILTIN_SIM_ROBOTS if r not in tasks[t].unreachable]


def env_ids() -> list[str]:
    """All registered ids, task-major."""
    return [env_id(t, r) for t, r in _pairs()]


def register_envs() -> None:
    """Register every id with Gymnasium (idempotent)."""
    import gymnasium

    for task, robot in _pairs():
        gid = env_id(task, robot)
        if gid in gymnasium.registry:
            continue
        gymnasium.register(
            id=gid,
            entry_point=ENTRY_POINT,
            kwargs={"task": task, "robot": robot},
            max_episode_steps=None,
            disable_env_checker=True,
        )


def registered_robot_ids(registry: str | None = None) -> list[str]:
    """Register ``xembody/<Task>-<Robot>-v0`` for every ``mujoco_urdf`` robot of the registry.

    ``<Robot>`` is the entry's ``simulator.robot`` (``ur3`` -> ``Ur3``); the registry is read
    (``registry`` or ``$XEMBODY_REGISTRY``), no simulator is imported. Returns the new ids.
    """
    import gymnasium

    from xembody.robots.registry import load_registry

    reg = load_registry(registry)
    out = []
    for name in reg:
        sim = reg[name].simulator
        if sim is None or sim.backend != "mujoco_urdf":
            continue
        for task in robosuite_tasks():
            gid = f"xembody/{task}-{sim.robot}-v0"
            if gid not in gymnasium.registry:
                gymnasium.register(
                    id=gid,
                    entry_point=ENTRY_POINT,
                    kwargs={"task": task, "robot": name, "registry": registry},
                    max_episode_steps=None,
                    disable_env_checker=True,
                )
                out.append(gid)
    return out


def register_all(registry: str | None = None) -> list[str]:
    """Register the built-in ids and those of the registry's simulated URDF robots (idempotent)."""
    register_envs()
    return registered_robot_ids(registry)
