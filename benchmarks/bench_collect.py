"""Collection throughput: recorded steps/s with 1 and 2 workers (with two 64x64 cameras and
without) against the env's own step rate, and memory as the number of episodes grows (it must
stay flat: episodes stream to disk).

Robot panda, task Lift, scripted expert. The floor is the environment stepped by the expert with
nothing recorded (the most a collector can reach per process). Each rate counts the whole run,
worker start-up and env creation included; 2 workers record twice the episodes of 1.
"""

from __future__ import annotations

import os
import tempfile
import time

from benchmarks._table import BenchRow

ROBOT, TASK, SIZE = "panda", "Lift", 64


def _env_rate(steps: int = 300) -> float:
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
            if n == 0:
                start = time.perf_counter()
        obs, _, term, trunc, _ = env.step(np.asarray(expert.act(obs), dtype=np.float32))
        done = term or trunc
        n += 1
    rate = n / (time.perf_counter() - start)
    env.close()
    return rate


def _collect_rate(workers: int, episodes: int, out: str, cameras: bool = True) -> float:
    from xembody.collect.collector import CollectConfig, collect
    from xembody.collect.worker import WorkerOptions

    options = WorkerOptions(
        image_size=SIZE, failure_fraction=0.0, cameras=("image", "wrist_image") if cameras else ()
    )
    config = CollectConfig(
        tasks=(TASK,), robots=(ROBOT,), episodes=episodes, sessions=1, workers=workers, out=out,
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
        one = _collect_rate(1, 8, os.path.join(tmp, "w1"))
        two = _collect_rate(2, 16, os.path.join(tmp, "w2"))
        one_lowdim = _collect_rate(1, 16, os.path.join(tmp, "l1"), cameras=False)
        two_lowdim = _collect_rate(2, 32, os.path.join(tmp, "l2"), cameras=False)
        # memory: the in-process collector after 4 and after 16 more episodes
        _collect_rate(1, 4, os.path.join(tmp, "m"))
        rss_small = _rss_mb()
        _collect_rate(1, 20, os.path.join(tmp, "m"))
        rss_large = _rss_mb()
    return [
        BenchRow("collect steps/s, 1 worker", one, floor, "env step rate, nothing recorded", "steps/s"),
        BenchRow("collect steps/s, 2 workers", two, one, "1 worker", "steps/s"),
        BenchRow("collect steps/s, 2 workers, no cameras", two_lowdim, one_lowdim, "1 worker", "steps/s"),
        BenchRow("collector RSS after 20 vs 4 episodes", rss_large, rss_small, "after 4 episodes", "MiB"),
    ]  # fmt: skip
