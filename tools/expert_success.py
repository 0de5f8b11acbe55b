"""Success rate of the scripted experts, robot x task, over seeded episodes.

    .venv/bin/python tools/expert_success.py [--seeds 50] [--tasks Lift Stack] [--robots panda ...]
        [--failure-fraction 0.0] [--jobs 2]
        [--lift-after K] [--lift-speed S] [--settled-mm M] [--yaw-offset DEG] [--aim-offset MM]

Prints one row per robot and one column per task (percent of episodes that reached success within
the task's horizon, lowdim observations). Seeds are ``0 .. seeds-1`` for both env and expert.

The perturbations test how tolerant each gripper is of the expert's grasp (README, five arms):
``--lift-after K`` lifts exactly K closing steps after the close command instead of when the
fingers settle, ``--lift-speed S`` lifts at S scaled units per step (0.3 = 15 mm, the default),
``--settled-mm M`` counts the fingers as settled at a width change under M mm per step (0.5),
``--yaw-offset DEG`` grasps DEG degrees off the object's face, ``--aim-offset MM`` with the TCP
MM millimetres off the object's centre along the closing axis (the TCP's y: from the left jaw
towards the right one; a one-jaw gripper's fixed jaw is its left one), the tolerance of a grasp to
a policy's aim.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Perturbation:
    """Changes to the scripted expert (None: the expert's own)."""

    lift_after: int | None = None
    lift_speed: float | None = None
    settled_mm: float | None = None
    yaw_offset_deg: float = 0.0
    aim_offset_mm: float = 0.0

    def apply(self, expert: Any) -> Any:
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


def run_cell(
    task: str, robot: str, seeds: int, failure_fraction: float, perturbation: Perturbation
) -> tuple[str, str, float, float]:
    import xembody.envs as xe
    from xembody.envs.experts import expert_wins

    env = xe.make(task, robot, obs_mode="lowdim")
    expert = perturbation.apply(xe.make_expert(task, seed=0, failure_fraction=failure_fraction))
    t0 = time.time()
    wins = expert_wins(env, seeds, expert)
    env.close()
    return task, robot, 100.0 * wins / seeds, time.time() - t0


def main(argv: list[str] | None = None) -> int:
    from xembody.envs import BUILTIN_SIM_ROBOTS
    from xembody.envs.experts import EXPERTS

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=50)
    p.add_argument("--tasks", nargs="+", default=list(EXPERTS))
    p.add_argument("--robots", nargs="+", default=list(BUILTIN_SIM_ROBOTS))
    p.add_argument("--failure-fraction", type=float, default=0.0)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--lift-after", type=int, default=None)
    p.add_argument("--lift-speed", type=float, default=None)
    p.add_argument("--settled-mm", type=float, default=None)
    p.add_argument("--yaw-offset", type=float, default=0.0)
    p.add_argument("--aim-offset", type=float, default=0.0)
    args = p.parse_args(argv)
    perturbation = Perturbation(
        args.lift_after, args.lift_speed, args.settled_mm, args.yaw_offset, args.aim_offset
    )
    cells = [(t, r) for r in args.robots for t in args.tasks]
    results: dict[tuple[str, str], float] = {}
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = [
            pool.submit(run_cell, t, r, args.seeds, args.failure_fraction, perturbation)
            for t, r in cells
        ]
        for f in futures:
            task, robot, pct, secs = f.result()
            results[(task, robot)] = pct
            print(
                f"# {task:12s} {robot:8s} {pct:5.1f}%  ({secs:.0f} s)", file=sys.stderr, flush=True
            )
    print(
        f"expert success over {args.seeds} seeds (failure_fraction={args.failure_fraction:g}, "
        f"{perturbation})"
    )
    print("robot     " + "".join(f"{t:>14s}" for t in args.tasks))
    for r in args.robots:
        print(f"{r:10s}" + "".join(f"{results[(t, r)]:13.1f}%" for t in args.tasks))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
