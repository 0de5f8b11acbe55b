"""``xembody demo``: the main job end to end, reusing whatever is already there.

collect (scripted experts, three robots, Lift) -> build ``xdemo`` (each embodiment and ``all``) ->
validate -> the pooled-vs-single diagnostic, low-dimensional or (``--obs image``) from two
cameras' pixels. Each stage skips work already done.
Each stage's wall time and the cores it used are printed and written to ``demo-timings.json``,
with the stage's ``xembody`` arguments.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

from xembody.cli._common import add_image_size, add_no_progress, add_registry, add_start

#: each stage's wall seconds, CPU seconds (this process and its workers) and cores used
TIMINGS_FILE = "demo-timings.json"
#: the defaults of --episodes, --image-size, --steps, --eval-rollouts per --obs
LOWDIM_DEFAULTS = {"episodes": 150, "image_size": 0, "steps": 10000, "eval_rollouts": 20}
IMAGE_DEFAULTS = {"episodes": 100, "image_size": 64, "steps": 3000, "eval_rollouts": 10}


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "demo", help="run the main job end to end (collect, build, validate, diagnose)"
    )
    p.add_argument(
        "--obs",
        choices=("lowdim", "image"),
        default="lowdim",
        help="lowdim (default): no cameras, the policies see the objects' poses; image: record "
        "two cameras and diagnose from pixels (the CPU-sized image policy unless on a GPU), with "
        "the image defaults of --episodes, --image-size, --steps and --eval-rollouts",
    )
    p.add_argument(
        "--workdir",
        default=None,
        help="where everything is written (default: out/demo, with --obs image out/demo-image)",
    )
    p.add_argument("--robots", default="panda,ur5e,kinova3")
    p.add_argument("--task", default="Lift")
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        help="episodes per robot (default 150, about 100 reach the train split: the diagnostic's "
        f"single-robot policies need that many to succeed reliably; --obs image: "
        f"{IMAGE_DEFAULTS['episodes']})",
    )
    add_image_size(
        p,
        0,
        "record two N x N cameras (default: 0, no cameras, as the lowdim diagnostic needs; --obs "
        f"image: N, or {IMAGE_DEFAULTS['image_size']} when 0; cameras make collection several "
        "times slower on CPU rendering)",
    )
    p.add_argument("--sessions", type=int, default=10)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument(
        "--steps",
        type=int,
        default=None,
        help="BC gradient steps per configuration (default: 10000; --obs image: "
        f"{IMAGE_DEFAULTS['steps']})",
    )
    p.add_argument(
        "--eval-rollouts",
        type=int,
        default=None,
        help=f"rollouts per cell (default: 20; --obs image: {IMAGE_DEFAULTS['eval_rollouts']})",
    )
    p.add_argument("--seed", type=int, default=0)
    add_start(
        p,
        "arm placement at reset for collection and closed-loop evaluation",
    )
    add_registry(p)
    add_no_progress(p)
    p.set_defaults(handler=_run)


def _stage(title: str) -> None:
    print(f"\n== {title} ==", flush=True)


def _run(args: argparse.Namespace) -> int:
    from xembody.cli import main as cli
    from xembody.errors import UsageError

    defaults = IMAGE_DEFAULTS if args.obs == "image" else LOWDIM_DEFAULTS
    for name, value in defaults.items():
        if getattr(args, name) is None or (name == "image_size" and args.image_size == 0):
            setattr(args, name, value)
    if args.image_size < 0:
        raise UsageError(
            f"--image-size: expected 0 (no cameras) or N >= 1, found {args.image_size}"
        )
    work = Path(args.workdir or ("out/demo-image" if args.obs == "image" else "out/demo"))
    raw, data_dir, results = work / "raw", work / "tensorflow_datasets", work / "results"
    os.environ.setdefault("TFDS_DATA_DIR", str(data_dir))
    quiet = ["--no-progress"] if args.no_progress else []
    steps: list[tuple[str, list[str]]] = [
        ("collect", ["collect", "--task", args.task, "--robots", args.robots,
                     "--episodes", str(args.episodes), "--sessions", str(args.sessions),
                     "--workers", str(args.workers), "--raw", str(raw), "--seed", str(args.seed),
                     "--start", args.start, "--image-size", str(args.image_size), *quiet]),
        ("build", ["build", "--raw", str(raw), "--data-dir", str(data_dir),
                   "--configs", "all," + args.robots, "--on-bad-recording", "quarantine",
                   *quiet]),
        ("validate", ["validate", "xdemo/all", "--data-dir", str(data_dir),
                      "--plots", str(work / "plots"), "--json", str(work / "validation.json")]),
        ("diagnose", ["diagnose", "--task", args.task, "--robots", args.robots,
                      "--steps", str(args.steps), "--eval-rollouts", str(args.eval_rollouts),
                      "--seed", str(args.seed), "--data-dir", str(data_dir), "--out", str(results),
                      "--start", args.start, "--workers", str(args.workers), "--raw", str(raw),
                      "--obs", args.obs, *quiet]),
    ]  # fmt: skip
    from xembody.cli import COMMAND_MODULES

    timings: dict[str, dict[str, float | list[str]]] = {}
    for name, argv in steps:
        if name not in COMMAND_MODULES:
            print(f"\n== {name}: not available in this version, skipped ==")
            continue
        _stage(f"{name}: xembody {' '.join(argv)}")
        wall, cpu = time.perf_counter(), _cpu_seconds()
        code = cli(argv)
        wall, cpu = time.perf_counter() - wall, _cpu_seconds() - cpu
        timings[name] = {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
                         "cores": round(cpu / wall, 2) if wall > 0 else 0.0,
                         "argv": argv}  # fmt: skip
        print(f"== {name}: {wall:.0f} s, {cpu / wall if wall > 0 else 0:.1f} cores used ==")
        if code not in (0, None):
            print(f"stage {name} failed with exit status {code}")
            return int(code)
    from xembody.cli._common import write_text_report

    write_text_report(work / TIMINGS_FILE, json.dumps(timings, indent=2) + "\n")
    print(
        f"\nEverything is under {work}/: raw recordings {raw}, datasets {data_dir}, results {results}"
        f"; stage timings {work / TIMINGS_FILE}"
    )
    return 0


def _cpu_seconds() -> float:
    """CPU seconds of this process and of its finished child processes (the workers)."""
    import resource

    own, children = (resource.getrusage(who) for who in (resource.RUSAGE_SELF,
                                                          resource.RUSAGE_CHILDREN))  # fmt: skip
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime
