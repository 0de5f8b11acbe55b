"""``xembody collect``: scripted demonstrations across robots, in each robot's native format."""

from __future__ import annotations

import argparse
from typing import Any

from xembody.cli._common import (
    _Deprecated,
    add_command,
    add_image_size,
    add_no_progress,
    add_raw,
    add_registry,
    add_start,
    config_from_args,
)
from xembody.errors import UsageError


def register(subparsers: Any) -> None:
    p = add_command(
        subparsers,
        "collect",
        "record scripted demonstrations on several robots (resumable, parallel)",
        """Records expert episodes into <raw>/<robot>/<task>/session_<k>.h5. Re-running the same
        command collects only what is missing; a killed run loses at most the episodes in flight.""",
    )
    p.add_argument("--task", default="Lift", help="task, or comma-separated tasks")
    p.add_argument("--robots", default="panda,ur5e,kinova3")
    p.add_argument("--episodes", type=int, default=50, help="episodes per robot and task")
    p.add_argument("--sessions", type=int, default=5, help="collection sessions per robot and task")
    p.add_argument("--workers", type=int, default=2)
    add_raw(
        p, "where the recordings are written (default: data/raw)", default="data/raw", old="--out"
    )
    add_image_size(p, 128, "record two N x N cameras (0: no cameras; default 128)")
    p.add_argument(
        "--no-images", dest="image_size", nargs=0, const=0, action=_Deprecated,
        replacement="--image-size 0", help=argparse.SUPPRESS,
    )  # fmt: skip
    p.add_argument("--failure-fraction", type=float, default=0.15)
    add_start(
        p,
        "arm placement at reset: canonical = IK to the task's start TCP pose (same for every "
        "robot), native = robosuite's initial joints (default: canonical)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--replay", metavar="FILE", help="replay a recording and check it reproduces")
    p.add_argument("--episode", type=int, default=None, help="with --replay: one episode id")
    add_registry(p)
    add_no_progress(p)
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    if args.replay:
        from xembody.collect.replay import replay

        reports = replay(args.replay, args.episode)
        for r in reports:
            print(r.summary())
        return 0 if all(r.ok for r in reports) else 1
    from xembody.collect.collector import CollectConfig, collect
    from xembody.collect.worker import WorkerOptions
    from xembody.robots import load_registry

    if args.episodes < 1:
        raise UsageError(f"--episodes: expected an integer >= 1, found {args.episodes}")
    if args.image_size != 0 and not 16 <= args.image_size <= 512:
        raise UsageError(
            f"--image-size: expected 0 (no cameras) or an integer in [16, 512], found "
            f"{args.image_size}"
        )
    robots = tuple(r.strip() for r in args.robots.split(",") if r.strip())
    tasks = tuple(t.strip() for t in args.task.split(",") if t.strip())
    registry = load_registry()
    for r in robots:
        registry[r]
    from xembody.envs import get_task

    for t in tasks:
        get_task(t)
    cameras = ("image", "wrist_image") if args.image_size > 0 else ()
    options = config_from_args(
        WorkerOptions, args, cameras=cameras, image_size=args.image_size or 128
    )
    config = config_from_args(
        CollectConfig, args, tasks=tasks, robots=robots, options=options, out=args.raw
    )
    summary = collect(config, progress=not args.no_progress)
    print(
        f"recorded {summary.recorded} episodes ({summary.steps} steps) in {summary.seconds:.0f} s, "
        f"skipped {summary.skipped} already finished"
    )
    for key, (s, n) in sorted(summary.successes.items()):
        print(f"  {key:24s} {s:4d}/{n:<4d} successful ({100 * s / n:.0f}%)")
    print(f"recordings under {args.raw}/")
    return 0
