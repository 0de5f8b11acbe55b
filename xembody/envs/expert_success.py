"""How often the scripted experts succeed, robot x task, over seeded episodes
(``xembody robots expert``).

Every cell runs the episodes seeded ``0 .. seeds - 1`` (lowdim observations, the expert's own seed
0) and counts those that reach success within the task's horizon. A :class:`Perturbation` changes
the expert's grasp to show how tolerant a gripper is of it: lift a fixed number of closing steps
after the close command instead of when the fingers settle, lift at another speed, count the
fingers as settled at another width change, grasp at a yaw off the object's face, or aim the TCP
off the object's centre along the closing axis (the TCP's y: from the left jaw towards the right
one; a one-jaw gripper's fixed jaw is its left one), the tolerance of a grasp to a policy's aim.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Perturbation:
    """Changes to the scripted expert (``None`` / 0: the expert's own)."""

    #: lift exactly this many closing steps after the close command
    lift_after: int | None = None
    #: lift speed, scaled action units per step
    lift_speed: float | None = None
    #: the fingers count as settled at a width change under this many mm per step
    settled_mm: float | None = None
    #: grasp this many degrees off the object's face
    yaw_offset_deg: float = 0.0
    #: aim the TCP this many mm off the object's centre along the closing axis
    aim_offset_mm: float = 0.0

    def apply(self, expert: Any) -> Any:
        """``expert`` (a :class:`~xembody.envs.experts.ScriptedExpert`) with the changes made."""
        import numpy as np

        from xembody.envs.experts import down_rotation

        if self.lift_after is not None:
            expert.min_close_steps = expert.max_close_steps = self.lift_after
        if self.lift_speed is not None:
            expert.lift_speed = self.lift_speed
        if self.settled_mm is not None:
            expert.settled_m = self.settled_mm / 1000.0
        offset = np.radians(self.yaw_offset_deg)
        if offset:
            base = type(expert)

            class Offset(base):  # type: ignore[misc, valid-type]
                def _grasp_rotation(self, R_tcp: Any, R_obj: Any, symmetric: int = 4) -> Any:
                    if self.ep.closing_angle is None:
                        super()._grasp_rotation(R_tcp, R_obj, symmetric)
                        self.ep.closing_angle += offset
                    return down_rotation(self.ep.closing_angle)

            expert.__class__ = Offset
        aim = self.aim_offset_mm / 1000.0
        if aim:
            from xembody.robots.transforms import quat_xyzw_to_matrix

            base = type(expert)

            class Aimed(base):  # type: ignore[misc, valid-type]
                def _pick(self, p: Any, R: Any, width: Any, obj: Any, grasp_dz: Any) -> Any:
                    R_goal = self._grasp_rotation(R, np.asarray(quat_xyzw_to_matrix(obj[3:7])))
                    shifted = np.array(obj, dtype=np.float64)
                    shifted[:3] += aim * R_goal[:, 1]
                    return super()._pick(p, R, width, shifted, grasp_dz)

            expert.__class__ = Aimed
        return expert

    def __str__(self) -> str:
        changed = [
            f"{name}={value:g}"
            for name, value, default in (
                ("lift_after", self.lift_after, None),
                ("lift_speed", self.lift_speed, None),
                ("settled_mm", self.settled_mm, None),
                ("yaw_offset_deg", self.yaw_offset_deg, 0.0),
                ("aim_offset_mm", self.aim_offset_mm, 0.0),
            )
            if value != default
        ]
        return ", ".join(changed) or "the expert's own grasp"


@dataclass(frozen=True)
class Cell:
    """One robot on one task: ``wins`` of ``episodes`` succeeded, in ``seconds``."""

    task: str
    robot: str
    wins: int
    episodes: int
    seconds: float

    @property
    def percent(self) -> float:
        return 100.0 * self.wins / self.episodes


def run_cell(
    task: str,
    robot: str,
    seeds: int,
    failure_fraction: float = 0.0,
    perturbation: Perturbation = Perturbation(),
) -> Cell:
    """The expert of ``task`` (changed by ``perturbation``) on ``robot``, episodes seeded
    ``0 .. seeds - 1``."""
    import xembody.envs as xe
    from xembody.envs.experts import expert_wins

    start = time.perf_counter()
    env = xe.make(task, robot, obs_mode="lowdim")
    try:
        expert = perturbation.apply(xe.make_expert(task, seed=0, failure_fraction=failure_fraction))
        wins = expert_wins(env, seeds, expert)
    finally:
        env.close()
    return Cell(task, robot, wins, seeds, time.perf_counter() - start)


def expert_success(
    tasks: Sequence[str],
    robots: Sequence[str],
    *,
    seeds: int = 50,
    failure_fraction: float = 0.0,
    perturbation: Perturbation = Perturbation(),
    workers: int = 1,
    progress: bool = False,
) -> list[Cell]:
    """Every (robot, task) cell, robots first; ``workers`` > 1: that many processes, one simulator
    each."""
    from xembody._progress import progress_bar

    jobs = [(t, r, seeds, failure_fraction, perturbation) for r in robots for t in tasks]
    bar = progress_bar(len(jobs), "robots expert", "cell", enabled=progress)
    if workers <= 1:
        cells = []
        for job in jobs:
            cells.append(run_cell(*job))
            bar.update(1)
        bar.close()
        return cells
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    context = multiprocessing.get_context("spawn")  # each worker: its own simulator
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = [pool.submit(run_cell, *job) for job in jobs]
        out = []
        for future in futures:
            out.append(future.result())
            bar.update(1)
    bar.close()
    return out


def format_table(cells: Sequence[Cell], failure_fraction: float, perturbation: Perturbation) -> str:
    """One row per robot, one column per task: the percent of episodes that succeeded."""
    tasks = list(dict.fromkeys(c.task for c in cells))
    robots = list(dict.fromkeys(c.robot for c in cells))
    by = {(c.task, c.robot): c for c in cells}
    episodes = sorted({c.episodes for c in cells})
    lines = [
        f"expert success over {', '.join(map(str, episodes))} seeds "
        f"(failure_fraction={failure_fraction:g}, {perturbation})",
        "robot     " + "".join(f"{t:>14s}" for t in tasks),
    ]
    for r in robots:
        lines.append(f"{r:10s}" + "".join(f"{by[(t, r)].percent:13.1f}%" for t in tasks))
    return "\n".join(lines)


__all__ = ["Cell", "Perturbation", "expert_success", "format_table", "run_cell"]
