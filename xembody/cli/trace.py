"""``xembody trace``: one diagnostic policy's closed-loop rollouts, step by step, around the grasp."""

from __future__ import annotations

import argparse
import os
from typing import Any

from xembody.cli._common import add_command, add_data_dir, add_no_progress, add_registry, add_start


def register(subparsers: Any) -> None:
    from xembody.cli.diagnose import DEFAULTS, add_history_args
    from xembody.diagnose.trace import POLICIES, TraceConfig

    p = add_command(
        subparsers,
        "trace",
        "trace one diagnostic policy's rollouts around the grasp",
        """Train one policy as 'xembody diagnose' does (--policy single on xdemo/<robot>, or
        pooled on the --robots of xdemo/all), roll it out on --robot and write every step (TCP,
        object, finger width, action) to <out>/traces.json. It prints, for the successes and the
        failures, the TCP-object offset at the first close command, how many steps later the
        policy first commands 'up' and the finger width then, whether it re-opened, the deepest
        TCP dive below the close height, and how far the TCP rose over the object and the object
        itself while the fingers stayed closed: where a failure phase of the diagnostic points,
        what the policy did there.""",
    )
    p.add_argument("--robot", required=True, help="the robot to roll out on (a registry name)")
    p.add_argument("--policy", choices=POLICIES, default=TraceConfig.policy,
                   help="single: trained on xdemo/<robot>; pooled (default): on the --robots "
                   "of xdemo/all")  # fmt: skip
    p.add_argument("--robots", default=",".join(TraceConfig.robots),
                   help="the training robots of a pooled policy (comma-separated)")  # fmt: skip
    p.add_argument("--task", default=TraceConfig.task)
    p.add_argument("--steps", type=int, default=DEFAULTS.steps, help="gradient steps")
    p.add_argument("--obs-noise", type=float, default=DEFAULTS.obs_noise,
                   help="Gaussian noise on the standardized inputs while training")  # fmt: skip
    add_history_args(p)
    p.add_argument("--seed", type=int, default=DEFAULTS.seed)
    p.add_argument("--eval-rollouts", type=int, default=TraceConfig.eval_rollouts)
    p.add_argument("--workers", type=int, default=TraceConfig.workers,
                   help="processes for the rollouts")  # fmt: skip
    add_start(p, "how the rollout env places the arm at reset; must match the data's "
              "episode_metadata/start (default: canonical)", default=DEFAULTS.start)  # fmt: skip
    add_data_dir(p)
    p.add_argument("--out", default=TraceConfig.out, help="directory of traces.json")
    add_registry(p)
    add_no_progress(p)
    p.set_defaults(handler=_trace)


def _trace(args: argparse.Namespace) -> int:
    from xembody.cli._common import config_from_args
    from xembody.diagnose.trace import TraceConfig, run_trace
    from xembody.errors import UsageError
    from xembody.robots import load_registry

    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    for flag, value in (("--steps", args.steps), ("--eval-rollouts", args.eval_rollouts),
                        ("--history", args.history), ("--workers", args.workers)):  # fmt: skip
        if value < 1:
            raise UsageError(f"{flag}: expected an integer >= 1, found {value}")
    robots = tuple(r.strip() for r in args.robots.split(",") if r.strip())
    registry = load_registry()
    for name in (args.robot, *robots):
        registry[name]  # raises UnknownEmbodimentError with a suggestion
    config = config_from_args(TraceConfig, args, robots=robots)
    for line in run_trace(config, progress=not args.no_progress).lines():
        print(line)
    return 0
