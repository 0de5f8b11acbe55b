"""``xembody diagnose``: the pooled-vs-single behaviour-cloning transfer experiment."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from xembody.cli._common import (
    add_command,
    add_data_dir,
    add_no_progress,
    add_registry,
    add_start,
    config_from_args,
)
from xembody.diagnose.experiment import BUDGETS, DiagnoseConfig
from xembody.errors import UsageError

#: the experiment's defaults (numpy-only import): one place for steps and noise
DEFAULTS = DiagnoseConfig()


def add_history_args(p: argparse.ArgumentParser) -> None:
    """``--history`` and ``--history-inputs`` with the experiment's defaults (also the tools')."""
    p.add_argument(
        "--history",
        type=int,
        default=DEFAULTS.history,
        help="frames the policy sees per step: 1 is memoryless; 2 (default) adds the change "
        "since the previous frame of the inputs --history-inputs names",
    )
    p.add_argument(
        "--history-inputs",
        choices=("all", "gripper"),
        default=DEFAULTS.history_inputs,
        help="with --history > 1: the change of the gripper width alone (default: how fast the "
        "fingers still close), or of every input",
    )


def register(subparsers: Any) -> None:
    p = add_command(
        subparsers,
        "diagnose",
        "train BC on robot A, on B, and pooled; evaluate offline and in closed loop",
        """Reads xdemo/<robot> and xdemo/all with tfds.load (build them first with 'xembody build').
        Before training it writes an alignment report of the training data per pair of robots
        (start pose, TCP-object offsets at the start and the grasp, action distributions, gripper
        gap, tracking gain and lag) naming the largest misalignment. Then it trains one policy
        per configuration (single, embodiment-blind pooled, pooled with a one-hot embodiment
        input, leave-one-out) with the same seed and an explicit budget (--budget), and reports
        success rates with Wilson 95% intervals, each failed rollout's phase (not reached, no
        close, missed, dropped, timed out) and a verdict per robot. --target-episodes K runs the
        low-data transfer experiment instead.""",
    )
    p.add_argument("--task", default="Lift")
    p.add_argument("--robots", default="panda,ur5e", help="comma-separated registry names")
    p.add_argument(
        "--obs",
        choices=("lowdim", "image"),
        default="lowdim",
        help="lowdim: the arm's state and the objects' poses; image: the cameras and the arm's "
        "state, no object poses (the policy finds the objects in the pixels)",
    )
    p.add_argument("--episodes-per-robot", type=int, default=None)
    p.add_argument(
        "--steps", type=int, default=DEFAULTS.steps, help="gradient steps per configuration"
    )
    p.add_argument(
        "--batch-size",
        type=int,
        default=None,
        help="samples per gradient step (default: 256; 64 for --obs image with the conv encoder)",
    )
    p.add_argument(
        "--encoder",
        choices=("auto", "conv", "resnet"),  # models.ENCODERS (torch-free here)
        default=DEFAULTS.encoder,
        help="--obs image: conv (four strided convolutions, sized for a CPU) or resnet "
        "(ResNet-18-style, for a GPU); auto (default): resnet when training on a GPU, else conv",
    )
    p.add_argument(
        "--crop",
        type=int,
        default=None,
        metavar="PIXELS",
        help="--obs image: train on random (size - PIXELS)^2 crops, evaluate the centre crop "
        "(default: 8 with the conv encoder, 0 with resnet)",
    )
    p.add_argument(
        "--device",
        default=DEFAULTS.device,
        help="torch device to train on: auto (default: CUDA when torch sees a GPU, else the "
        "CPU), cpu, cuda, cuda:N; rollouts run on the CPU",
    )
    p.add_argument(
        "--obs-noise",
        type=float,
        default=DEFAULTS.obs_noise,
        help="Gaussian noise on the standardized inputs while training (0 = none)",
    )
    p.add_argument(
        "--chunk",
        type=int,
        default=None,
        help="predict an action chunk of k steps, temporally ensembled (default: 8 on Stack, "
        "where single-step policies fail, 1 on every other task)",
    )
    add_history_args(p)
    p.add_argument("--eval-rollouts", type=int, default=20)
    p.add_argument(
        "--workers",
        type=int,
        default=DEFAULTS.workers,
        help="processes that train the policies and run their rollouts, torch on one thread "
        "each (default 1: this process); the results are the same for any number",
    )
    p.add_argument(
        "--budget",
        choices=BUDGETS,
        default=DEFAULTS.budget,
        help="steps: every policy trains for --steps gradient steps; epochs: each policy's steps "
        "scale with its data (steps * N / mean single-robot N), so every policy sees as many "
        "epochs as a single-robot policy at --steps (recorded per policy in diagnose.json)",
    )
    p.add_argument(
        "--target-episodes",
        type=int,
        default=None,
        metavar="K",
        help="low-data transfer: for each robot in turn as the target, train single on its first "
        "K training episodes (episode order) and pooled on those K plus all of the other robots', "
        "and compare the two on the target (closed-loop success, two-proportion p-value) instead "
        "of the full-data experiment",
    )
    p.add_argument(
        "--no-onehot",
        action="store_true",
        help="skip the extra pooled policy with a one-hot embodiment input (reported beside the "
        "embodiment-blind pooled verdict)",
    )
    p.add_argument(
        "--kinds",
        default=None,
        metavar="KINDS",
        help="comma-separated kinds of policy to train, of single, pooled, pooled-onehot, "
        "leave-one-out (default: all; the pooled-vs-single verdicts need single and pooled)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--seeds",
        type=int,
        default=DEFAULTS.seeds,
        metavar="N",
        help="train every policy N times (seeds SEED..SEED+N-1), each rolled out --eval-rollouts "
        "times: a cell's success counts all of their rollouts and lists each seed's (default: 1)",
    )
    p.add_argument(
        "--raw",
        metavar="DIR",
        default=None,
        help="the native recordings the dataset was built from: the alignment report's tracking "
        "gain and lag (commanded vs achieved TCP motion) come from them",
    )
    add_start(
        p,
        "how the rollout envs place the arm at reset; must match the data's "
        "episode_metadata/start (default: canonical)",
        default=DEFAULTS.start,
    )
    add_data_dir(p)
    p.add_argument("--out", default="results")
    p.add_argument("--no-closed-loop", action="store_true", help="offline evaluation only")
    p.add_argument(
        "--include-failures",
        action="store_true",
        help="also train on, and measure offline MSE on, unsuccessful episodes (default: "
        "successful ones only)",
    )
    add_registry(p)
    add_no_progress(p)
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")  # TF's C++ INFO lines, not ours
    robots = tuple(r.strip() for r in args.robots.split(",") if r.strip())
    if len(robots) < 2:
        raise UsageError(f"--robots: expected at least two robots, found {args.robots!r}")
    for flag, value, low in (
        ("--steps", args.steps, 1),
        ("--eval-rollouts", args.eval_rollouts, 1),
        ("--batch-size", 1 if args.batch_size is None else args.batch_size, 1),
        ("--crop", 0 if args.crop is None else args.crop, 0),
        ("--chunk", 1 if args.chunk is None else args.chunk, 1),
        ("--history", args.history, 1),
        ("--workers", args.workers, 1),
        ("--seeds", args.seeds, 1),
    ):
        if value < low:
            raise UsageError(f"{flag}: expected an integer >= {low}, found {value}")
    if not 0.0 <= args.obs_noise <= 1.0:
        raise UsageError(f"--obs-noise: expected a number in [0, 1], found {args.obs_noise}")
    if args.episodes_per_robot is not None and args.episodes_per_robot < 1:
        raise UsageError(
            f"--episodes-per-robot: expected an integer >= 1, found {args.episodes_per_robot}"
        )
    if args.target_episodes is not None and args.target_episodes < 1:
        raise UsageError(
            f"--target-episodes: expected an integer >= 1, found {args.target_episodes}"
        )
    if (
        args.target_episodes is not None
        and args.episodes_per_robot is not None
        and args.target_episodes > args.episodes_per_robot
    ):
        raise UsageError(
            f"--target-episodes: expected at most --episodes-per-robot "
            f"({args.episodes_per_robot}), found {args.target_episodes}"
        )
    if args.data_dir is not None and not Path(args.data_dir).is_dir():
        raise UsageError(
            f"--data-dir: {args.data_dir} is not a directory (build the datasets first with "
            "'xembody build --data-dir DIR')"
        )
    from xembody.robots import load_registry

    registry = load_registry()
    for r in robots:
        registry[r]  # raises UnknownEmbodimentError with a suggestion
    from xembody.diagnose.experiment import run_diagnostic

    config = config_from_args(
        DiagnoseConfig,
        args,
        robots=robots,
        closed_loop=not args.no_closed_loop,
        successful_only=not args.include_failures,
        onehot=not args.no_onehot,
        kinds=None if args.kinds is None else tuple(k.strip() for k in args.kinds.split(",")),
    )
    result = run_diagnostic(config, progress=not args.no_progress)
    print(result.table())
    print(f"\nwrote {args.out}/diagnose.json, diagnose.txt, diagnose.png")
    return 0
