"""Robosuite arms as Gymnasium environments in the common spaces, and scripted experts.

Importing this package registers ``xembody/<Task>-<Robot>-v0`` for every task x built-in robot
(string entry points; robosuite loads only when an environment is made).
"""

from __future__ import annotations

from typing import Any

from xembody.envs.registration import env_id, env_ids, register_envs
from xembody.envs.robots import BUILTIN_SIM_ROBOTS, resolve_robot
from xembody.envs.tasks import TASKS, TaskSpec, get_task

__all__ = [
    "BUILTIN_SIM_ROBOTS",
    "TASKS",
    "TaskSpec",
    "XEmbodyEnv",
    "env_id",
    "env_ids",
    "get_task",
    "make",
    "make_expert",
    "register_envs",
    "resolve_robot",
]


def make(task: str, robot: str, **kwargs: Any) -> Any:
    """Build :class:`~xembody.envs.env.XEmbodyEnv` for ``task`` on ``robot`` (see its docstring).

    Keyword arguments: ``image_size=128``, ``cameras=("image", "wrist_image")``,
    ``obs_mode="rgb" | "lowdim"``, ``seed=None``, ``render_quality="fast" | "full"``, ``horizon``.
    """
    from xembody.envs.env import XEmbodyEnv

    return XEmbodyEnv(task, robot, **kwargs)


def __getattr__(name: str) -> Any:
    if name == "XEmbodyEnv":
        from xembody.envs.env import XEmbodyEnv

        return XEmbodyEnv
    if name == "make_expert":
        from xembody.envs.experts import make_expert

        return make_expert
    raise AttributeError(f"module 'xembody.envs' has no attribute {name!r}")


register_envs()
