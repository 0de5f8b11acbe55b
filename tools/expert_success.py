"""Success rate of the scripted experts, robot x task, over seeded episodes.

    .venv/bin/python tools/expert_success.py [--seeds 50] [--tasks Lift Stack] [--robots panda ...]
        [--failure-fraction 0.0] [--jobs 2]

Prints one row per robot and one column per task (percent of episodes that reached success within
the task's horizon, lowdim observations). Seeds are ``0 .. seeds-1`` for both env and expert.
"""

from __future__ import annotations

import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor


def run_cell(
    task: str, robot: str, seeds: int, failure_fraction: float
) -> tuple[str, str, float, float]:
    import xembody.envs as xe

    env = xe.make(task, robot, obs_mode="lowdim")
    expert = xe.make_expert(task, seed=0, failure_fraction=failure_fraction)
    t0 = time.time()
    wins = 0
    for seed in range(seeds):
        obs, info = env.reset(seed=seed)
        expert.reset()
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(expert.act(obs))
            done = terminated or truncated
        wins += bool(info["success"])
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
    args = p.parse_args(argv)
    cells = [(t, r) for r in args.robots for t in args.tasks]
    results: dict[tuple[str, str], float] = {}
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(run_cell, t, r, args.seeds, args.failure_fraction) for t, r in cells]
        for f in futures:
            task, robot, pct, secs = f.result()
            results[(task, robot)] = pct
            print(
                f"# {task:12s} {robot:8s} {pct:5.1f}%  ({secs:.0f} s)", file=sys.stderr, flush=True
            )
    print(f"expert success over {args.seeds} seeds (failure_fraction={args.failure_fraction:g})")
    print("robot     " + "".join(f"{t:>14s}" for t in args.tasks))
    for r in args.robots:
        print(f"{r:10s}" + "".join(f"{results[(t, r)]:13.1f}%" for t in args.tasks))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
