"""Training-seed spread of the diagnostic's single and pooled policies (not part of `make test`).

Trains, for each seed, a single-robot policy per robot and one embodiment-blind pooled policy with
the diagnostic's own functions and defaults (10,000 steps, input noise 0.02, successful episodes),
rolls each out ``--rollouts`` times on its robot(s) with the diagnostic's seeds, and prints the
success per seed and the mean. Example (about 15 min on 2 cores)::

    python tools/seed_spread.py --data-dir tfds --robots panda,ur5e,kinova3 --seeds 0,1,2 --rollouts 30

``--evaluate panda`` trains and rolls out only panda's single policy, and the pooled policy (on all
``--robots``) only on panda. ``xembody diagnose --seeds N`` trains every policy of the diagnostic
(leave-one-out and one-hot too) over N seeds; this script is the cheaper subset.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np


def main() -> int:
    from xembody.cli.diagnose import add_history_args  # the experiment's defaults

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", required=True)
    parser.add_argument("--task", default="Lift")
    parser.add_argument("--robots", default="panda,ur5e,kinova3")
    parser.add_argument(
        "--evaluate", default=None, help="only these robots' single policies and pooled on them"
    )
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--rollouts", type=int, default=30)
    parser.add_argument("--steps", type=int, default=10_000)
    add_history_args(parser)
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = parser.parse_args()

    from xembody.diagnose.data import load_episodes, transitions_from_episodes
    from xembody.diagnose.evaluate import RolloutJob, RolloutPool
    from xembody.diagnose.models import PolicySpec
    from xembody.diagnose.train import TrainConfig, train_bc

    robots = args.robots.split(",")
    kw: dict[str, Any] = {"data_dir": args.data_dir, "successful_only": True}
    evaluated = args.evaluate.split(",") if args.evaluate else robots
    sets = {f"single {r}": (load_episodes(f"xdemo/{r}", "train", **kw), [r]) for r in evaluated}
    pooled = [e for r in robots for e in load_episodes("xdemo/all", "train", embodiments=[r], **kw)]
    sets["pooled"] = (pooled, evaluated)
    results: dict[str, dict[int, float]] = {}
    with RolloutPool(workers=2) as pool:  # the diagnostic's rollouts: same envs, same seeds
        for seed in map(int, args.seeds.split(",")):
            for name, (episodes, on) in sets.items():
                data = transitions_from_episodes(
                    episodes, history=args.history, history_inputs=args.history_inputs
                )
                spec = PolicySpec(
                    obs_dim=data.obs.shape[1],
                    history=args.history,
                    history_inputs=args.history_inputs,
                )
                config = TrainConfig(steps=args.steps, seed=seed, obs_noise=0.02)
                model = train_bc(data, spec, config)
                jobs = [RolloutJob(args.task, robot, args.rollouts) for robot in on]
                for robot, phases in zip(on, pool.run(model, jobs), strict=True):
                    rate = float(np.mean([p.outcome == "success" for p in phases]))
                    results.setdefault(f"{name} on {robot}", {})[seed] = rate
                    print(f"seed {seed}: {name} on {robot}: {100 * rate:.0f}%", flush=True)
    for key, by_seed in results.items():
        xs = 100 * np.array(list(by_seed.values()))
        print(f"{key}: mean {xs.mean():.0f}%, seeds {[round(x) for x in xs]}")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
