"""Gymnasium ids ``xembody/<Task>-<Robot>-v0`` for every task x built-in robot.

Registration uses a string entry point, so importing :mod:`xembody.envs` does not import robosuite.
"""

from __future__ import annotations

from xembody.envs.robots import BUILTIN_SIM_ROBOTS
from xembody.envs.tasks import TASKS

ENTRY_POINT = "xembody.envs.env:XEmbodyEnv"


def env_id(task: str, robot: str) -> str:
    """The Gymnasium id of ``task`` on the built-in ``robot`` (registry key or robosuite name)."""
    sim = BUILTIN_SIM_ROBOTS.get(robot, robot)
    return f"xembody/{task}-{sim}-v0"


def env_ids() -> list[str]:
    """All registered ids, task-major."""
    return [env_id(t, r) for t in TASKS for r in BUILTIN_SIM_ROBOTS]


def register_envs() -> None:
    """Register every id with Gymnasium (idempotent)."""
    import gymnasium

    for task in TASKS:
        for robot in BUILTIN_SIM_ROBOTS:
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
