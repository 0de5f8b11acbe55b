"""Can an arm do a task? Reach and joint limits of the task's grasp poses, checked before collection.

A task's objects lie in the same region of the canonical frame on every arm (docs/conventions.md,
"Task geometry": every arm is mounted at the same place in front of the same table). An arm that
cannot put its TCP, pointing down, at the corners of that region cannot do the task, and
``xembody collect`` refuses it with the reason before anything is written
(:func:`refuse_unreachable`), instead of recording episodes that fail at the far cubes.

:attr:`xembody.tasks.TaskSpec.reach_region` holds, per task, the box (canonical frame, metres)
where the scripted expert puts the TCP with the gripper down: the placement range of the object
from the grasp height up to the lift height. Each corner is solved by IK on the registry URDF
(joint limits included; from the initial joints and random starts, :data:`IK_SEEDS` in all) with
the gripper yawed by each of :data:`YAWS_DEG` (the expert turns the fingers to the cube's faces).
A task without a region is not checked.
"""

from __future__ import annotations

from collections.abc import Iterable
from itertools import product

import numpy as np

from xembody.errors import EnvError
from xembody.normalize.rotations import rpy_to_matrix
from xembody.robots.config import RobotConfig

__all__ = [
    "YAWS_DEG",
    "reach_region",
    "refuse_unreachable",
    "region_poses",
    "task_reach_problems",
]
#: gripper yaws (deg) about canonical z tried at each corner
YAWS_DEG: tuple[float, ...] = (-45.0, 0.0, 45.0)
#: IK starts per pose: the initial joints and random joints within the limits
IK_SEEDS = 16
#: IK tolerance of a reachable corner (m)
REACH_TOL_M = 1e-3


def reach_region(task: str) -> tuple[tuple[float, float], ...] | None:
    """The task's :attr:`~xembody.tasks.TaskSpec.reach_region` (``None``: unknown or unchecked)."""
    from xembody.tasks import TASKS

    spec = TASKS.get(task)
    return None if spec is None else spec.reach_region


def region_poses(
    region: tuple[tuple[float, float], ...],
) -> tuple[np.ndarray, list[tuple[tuple[float, ...], float]]]:
    """The grasp poses a task region asks of an arm: ``(T (n, 4, 4), [(corner, yaw deg), ...])``,
    the TCP pointing down at each corner of the box, yawed by each of :data:`YAWS_DEG`."""
    down = np.diag([1.0, -1.0, -1.0])
    targets, labels = [], []
    for corner in product(*region):
        for yaw in YAWS_DEG:
            T = np.eye(4)
            T[:3, :3] = rpy_to_matrix(np.array([0.0, 0.0, np.radians(yaw)])) @ down
            T[:3, 3] = corner
            targets.append(T)
            labels.append((corner, yaw))
    return np.stack(targets), labels


def task_reach_problems(config: RobotConfig, task: str) -> list[str]:
    """Why ``config``'s arm cannot do ``task`` (empty: it can, or the task is not checked)."""
    from xembody.robots.kinematics import kinematics_for

    region = reach_region(task)
    if region is None:
        return []
    kin = kinematics_for(config)
    targets, labels = region_poses(region)
    sim = config.simulator
    home = np.array(sim.init_qpos) if sim is not None and sim.init_qpos else None
    if home is None:
        home = 0.5 * (np.maximum(kin.lower, -np.pi) + np.minimum(kin.upper, np.pi))
    # from the initial joints and from random seeds: a corner is reachable if any converges
    rng = np.random.default_rng(0)
    lo, hi = np.maximum(kin.lower, -np.pi), np.minimum(kin.upper, np.pi)
    seeds = np.concatenate([home[None], rng.uniform(lo, hi, size=(IK_SEEDS - 1, kin.dof))])
    n = len(targets)
    result = kin.ik(
        np.repeat(targets, IK_SEEDS, axis=0),
        np.tile(seeds, (n, 1)),
        max_iters=300,
        tol_pos=REACH_TOL_M,
        tol_rot=1e-3,
    )
    converged = np.asarray(result.converged).reshape(n, IK_SEEDS).any(axis=1)
    pos_err = np.asarray(result.pos_err).reshape(n, IK_SEEDS).min(axis=1)
    bad = ~converged
    if not bad.any():
        return []
    worst = int(np.argmax(np.where(bad, pos_err, -1.0)))
    (x, y, z), yaw = labels[worst]
    return [
        f"robot {config.name!r} cannot do task {task!r}: {int(bad.sum())} of {len(targets)} "
        f"grasp poses of the task region x {list(region[0])}, y {list(region[1])}, z "
        f"{list(region[2])} m (canonical frame, gripper down) are out of reach, e.g. "
        f"({x:.3f}, {y:.3f}, {z:.3f}) yaw {yaw:g} deg misses by {pos_err[worst] * 1e3:.0f} mm"
    ]


def refuse_unreachable(robots: Iterable[str], tasks: Iterable[str]) -> None:
    """Raise :class:`EnvError` naming every (registered URDF robot, task) the arm cannot do.

    Checked for robots of the ``mujoco_urdf`` backend (the built-in arms all reach every task):
    the reach on the URDF (:func:`task_reach_problems`), then, on the simulated arm, a
    contact-free grasp pose and the payload at each corner
    (:func:`xembody.envs.limits.grasp_pose_problems`).
    """
    from xembody.robots import load_registry

    registry = load_registry()
    problems: list[str] = []
    tasks = list(tasks)
    for name in robots:
        config = registry[name]
        if config.simulator is None or config.simulator.backend != "mujoco_urdf":
            continue
        for task in tasks:
            found = task_reach_problems(config, task)
            region = reach_region(task)
            if not found and region is not None:
                found = _simulated_problems(name, task, region)
            problems.extend(found)
    if problems:
        raise EnvError("; ".join(problems) + "; nothing collected")


def _simulated_problems(
    robot: str, task: str, region: tuple[tuple[float, float], ...]
) -> list[str]:
    """:func:`~xembody.envs.limits.grasp_pose_problems` on a fresh env of ``robot`` in ``task``."""
    from xembody.envs.env import XEmbodyEnv
    from xembody.envs.limits import grasp_pose_problems

    env = XEmbodyEnv(task, robot, obs_mode="lowdim")
    try:
        env.reset(seed=0)
        return grasp_pose_problems(env, region)
    finally:
        env.close()
