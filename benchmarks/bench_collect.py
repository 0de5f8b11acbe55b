"""Collection throughput: recorded steps/s with 1 and 2 workers (with two 64x64 cameras and
without) against the env's own step rate, and memory as the number of episodes grows (it must
stay flat: episodes stream to disk).

Robot panda, task Lift, scripted expert, failure fraction 0. Every collection runs as
``python -m xembody collect`` in a new process, as a user runs it, so 1 worker and 2 workers pay
the same kind of start-up (imports, each worker's env creation and gripper calibration).

Per setting, one run of ``EPISODES_PER_WORKER`` episodes per worker:

- **steady state**: the steps/s a worker records once it runs (each episode's own seconds, which
  the worker measures, summed over every episode but each worker's first, the one that creates
  its environment), times the number of workers. Workers that fight over the cores run slower
  per episode, so this is where contention shows; it is the rate a long collection (the demo's
  450 episodes) runs at.
- **whole run**: steps / wall time of the run, start-up included, which short runs see.
- **start-up**: the run's wall seconds beyond its steps at the steady rate (process start,
  imports, environment creation and gripper calibration, and the final merge of the session).

The floor is the environment stepped by the expert with nothing recorded, in this process, after
one warm-up episode (the most a collector can reach per process).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

from benchmarks._table import BenchRow

ROBOT, TASK, SIZE = "panda", "Lift", 64
#: episodes per worker, with cameras (True) and without
EPISODES_PER_WORKER = {True: 16, False: 32}


def _env_rate(steps: int = 300) -> float:
    """Steps/s of the env and expert alone, after one warm-up episode (first-call compilation)."""
    import numpy as np

    from xembody.envs import make, make_expert

    env = make(TASK, ROBOT, image_size=SIZE)
    expert = make_expert(TASK, seed=0)
    done, n, seed = True, 0, 0
    start = 0.0
    while n < steps:
        if done:
            expert.reset()
            obs, _ = env.reset(seed=seed)
            seed += 1
            if seed == 2:  # the warm-up episode is over
                n, start = 0, time.perf_counter()
        obs, _, term, trunc, _ = env.step(np.asarray(expert.act(obs), dtype=np.float32))
        done = term or trunc
        n += 1
    rate = n / (time.perf_counter() - start)
    env.close()
    return rate


def _collect_cli(
    workers: int, episodes: int, out: str, cameras: bool
) -> tuple[list[int], list[float], float]:
    """Each episode's steps and seconds, and the wall seconds of one ``xembody collect`` in a new
    process."""
    from xembody.collect.manifest import Manifest

    cmd = [
        sys.executable, "-m", "xembody", "collect", "--task", TASK, "--robots", ROBOT,
        "--episodes", str(episodes), "--sessions", "1", "--workers", str(workers),
        "--raw", out, "--image-size", str(SIZE if cameras else 0), "--failure-fraction", "0",
        "--no-progress",
    ]  # fmt: skip
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    records = list(Manifest.load(out).records.values())
    return [r.steps for r in records], [r.seconds for r in records], wall


@dataclass(frozen=True)
class _Rates:
    steady: float  # steps/s of all workers, start-up excluded
    whole: float  # steps/s of the run, start-up included
    startup: float  # seconds of the run not explained by the steady rate


def _rates(workers: int, cameras: bool, out: str) -> _Rates:
    steps, seconds, wall = _collect_cli(
        workers, EPISODES_PER_WORKER[cameras] * workers, out, cameras
    )
    # each worker's first episode creates its environment: the longest ones
    order = sorted(range(len(steps)), key=lambda i: seconds[i])[: len(steps) - workers]
    steady = workers * sum(steps[i] for i in order) / sum(seconds[i] for i in order)
    return _Rates(steady, sum(steps) / wall, wall - sum(steps) / steady)


def _collect_rate(episodes: int, out: str) -> float:
    """In-process collection (1 worker), for the memory rows."""
    from xembody.collect.collector import CollectConfig, collect
    from xembody.collect.worker import WorkerOptions

    options = WorkerOptions(image_size=SIZE, failure_fraction=0.0)
    config = CollectConfig(
        tasks=(TASK,), robots=(ROBOT,), episodes=episodes, sessions=1, workers=1, out=out,
        options=options,
    )  # fmt: skip
    summary = collect(config, progress=False)
    return summary.steps / summary.seconds


def _rss_mb() -> float:
    import psutil

    return psutil.Process(os.getpid()).memory_info().rss / 2**20


def run() -> list[BenchRow]:
    floor = _env_rate()
    with tempfile.TemporaryDirectory() as tmp:
        cam1, cam2 = (_rates(w, True, os.path.join(tmp, f"cam{w}")) for w in (1, 2))
        low1, low2 = (_rates(w, False, os.path.join(tmp, f"low{w}")) for w in (1, 2))
        # memory: the in-process collector after 4 and after 16 more episodes
        _collect_rate(4, os.path.join(tmp, "m"))
        rss_small = _rss_mb()
        _collect_rate(20, os.path.join(tmp, "m"))
        rss_large = _rss_mb()
    steady, whole = "steady state", "whole run, start-up included"
    return [
        BenchRow(f"collect steps/s, 1 worker ({steady})", cam1.steady, floor,
                 "env step rate, nothing recorded", "steps/s"),
        BenchRow(f"collect steps/s, 2 workers ({steady})", cam2.steady, cam1.steady, "1 worker",
                 "steps/s"),
        BenchRow(f"collect steps/s, 2 workers, no cameras ({steady})", low2.steady, low1.steady,
                 "1 worker", "steps/s"),
        BenchRow(f"collect steps/s, 2 workers ({whole})", cam2.whole, cam1.whole, "1 worker",
                 "steps/s"),
        BenchRow(f"collect steps/s, 2 workers, no cameras ({whole})", low2.whole, low1.whole,
                 "1 worker", "steps/s"),
        BenchRow("collect start-up, 2 workers, cameras (lower is better)", cam2.startup,
                 cam1.startup, "1 worker", "s"),
        BenchRow("collect start-up, 2 workers, no cameras (lower is better)", low2.startup,
                 low1.startup, "1 worker", "s"),
        BenchRow("collector RSS after 20 vs 4 episodes", rss_large, rss_small, "after 4 episodes",
                 "MiB"),
    ]  # fmt: skip
