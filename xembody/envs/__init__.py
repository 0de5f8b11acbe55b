"""Robosuite arms as Gymnasium environments in the common spaces, and scripted experts.

Importing this package registers ``xembody/<Task>-<Robot>-v0`` for every task x built-in robot
and ``xembody/{Lift,Reach}-Fetch-v0`` (string entry points; robosuite and gymnasium-robotics load
only when an environment is made).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from xembody._lazy import lazy_exports
from xembody.envs.fetch import register_fetch_envs
from xembody.envs.registration import env_id, env_ids, register_all, register_envs
from xembody.envs.robots import BUILTIN_SIM_ROBOTS, resolve_robot
from xembody.tasks import TASKS, TaskSpec, get_task

if TYPE_CHECKING:
    from xembody.envs.env import XEmbodyEnv
    from xembody.envs.experts import make_expert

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
    "register_all",
    "register_envs",
    "resolve_robot",
]


def make(task: str, robot: str, **kwargs: Any) -> Any:
    """Build :class:`~xembody.envs.env.XEmbodyEnv` for ``task`` on ``robot`` (see its docstring).

    Keyword arguments: ``image_size=128``, ``cameras=("image", "wrist_image")``,
    ``obs_mode="rgb" | "lowdim"``, ``seed=None``, ``render_quality="fast" | "full"``, ``horizon``.
    A robot whose registry backend is ``gymnasium_robotics`` (``fetch``) gets
    :class:`~xembody.envs.fetch.FetchEnv` instead.
    """
    from xembody.robots.registry import load_registry

    reg = load_registry(kwargs.get("registry"))
    sim = reg[robot].simulator if robot in reg else None
    if sim is not None and sim.backend == "gymnasium_robotics":
        from xembody.envs.fetch import FetchEnv

        return FetchEnv(task, robot, **kwargs)
    from xembody.envs.env import XEmbodyEnv

    return XEmbodyEnv(task, robot, **kwargs)


__getattr__, __dir__ = lazy_exports(
    __name__, {"XEmbodyEnv": "xembody.envs.env", "make_expert": "xembody.envs.experts"}
)


register_envs()
register_fetch_envs()
