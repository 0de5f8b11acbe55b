"""The diagnostic's speed: one small diagnose run with 2 workers vs 1, and the training loop
against a bare torch loop of the same model and batch.

- "diagnose, 2 workers vs 1": demo-like data made here (collect Lift on panda, ur5e, kinova3, 20
  episodes each over 10 sessions, no cameras; build ``xdemo``), or the TFDS data dir in
  ``$XEMBODY_BENCH_DIAGNOSE_DATA`` (e.g. ``out/demo/tensorflow_datasets`` after ``make demo``);
  then ``run_diagnostic`` with the demo's settings but :data:`STEPS` steps and :data:`ROLLOUTS`
  rollouts per cell, with ``workers=2`` and with ``workers=1``: wall seconds, the ratio is
  parallel / serial (the outputs are checked equal).
- "train loop": ``train_bc`` on demo-sized data (:data:`N` transitions of the demo's pooled input
  width, batch 256, input noise 0.02, the action mask) vs a bare loop of the same model, optimizer
  and batch (random rows, forward, MSE, backward, AdamW step); steps per second of this thread's
  CPU time, so that other processes on the machine move it little; best of 3 interleaved runs.
- "image policy train step": seconds of thread CPU time per training step of the CPU-sized image
  policy (conv encoder, batch 64, two 64x64 cameras cropped to 56) vs the ResNet-style encoder at
  batch 256 (its batch on a GPU), one thread. A step includes building the model once, so the
  fastest of a few one-step runs is taken.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from benchmarks._table import BenchRow

if TYPE_CHECKING:
    from xembody.diagnose.data import Transitions

ROBOTS = ("panda", "ur5e", "kinova3")
STEPS, ROLLOUTS = 2000, 6
N, OBS_DIM, LOOP_STEPS = 30_000, 26, 600


def demo_like_data(root: Path) -> Path:
    """Collect and build a small demo-like data set under ``root``; its TFDS data dir."""
    from xembody.collect.collector import CollectConfig, collect
    from xembody.collect.worker import WorkerOptions
    from xembody.rlds.build import build

    raw, data = root / "raw", root / "tfds"
    options = WorkerOptions(cameras=())
    collect(CollectConfig(robots=ROBOTS, episodes=20, sessions=10, workers=2, out=str(raw),
                          options=options), progress=False)  # fmt: skip
    build(raw, data_dir=data, configs=["all", *ROBOTS], on_bad_recording="quarantine")
    return data


def _diagnose_seconds(data: Path, out: Path, workers: int) -> tuple[float, dict]:
    from xembody.diagnose.experiment import DiagnoseConfig, run_diagnostic

    config = DiagnoseConfig(robots=ROBOTS, steps=STEPS, eval_rollouts=ROLLOUTS,
                            data_dir=str(data), out=str(out), workers=workers)  # fmt: skip
    start = time.perf_counter()
    result = run_diagnostic(config)
    seconds = time.perf_counter() - start
    doc = json.loads(result.to_json())
    doc["config"].pop("workers")
    doc["config"].pop("out")
    return seconds, doc


def diagnose_row() -> BenchRow:
    with tempfile.TemporaryDirectory(prefix="bench_diagnose_") as tmp:
        given = os.environ.get("XEMBODY_BENCH_DIAGNOSE_DATA")
        data = Path(given) if given else demo_like_data(Path(tmp))
        parallel, a = _diagnose_seconds(data, Path(tmp) / "w2", 2)
        serial, b = _diagnose_seconds(data, Path(tmp) / "w1", 1)
    if a != b:
        raise RuntimeError("diagnose with 2 workers differs from 1 worker")
    return BenchRow("diagnose, 2 workers vs 1", parallel, serial, "1 worker", "s (lower is better)")


def _loop_data() -> Transitions:
    from xembody.diagnose.data import Transitions

    rng = np.random.default_rng(0)
    return Transitions(
        rng.standard_normal((N, OBS_DIM)).astype(np.float32),
        rng.uniform(-1, 1, (N, 7)).astype(np.float32),
        np.full(N, "panda"),
        np.arange(N) // 100,
        None,
        np.ones((N, 7), dtype=bool),
    )


def _train_bc_rate(data: Transitions) -> float:
    from xembody.diagnose.models import PolicySpec
    from xembody.diagnose.train import TrainConfig, train_bc

    start = time.thread_time()
    train_bc(data, PolicySpec(obs_dim=OBS_DIM), TrainConfig(steps=LOOP_STEPS, obs_noise=0.02))
    return LOOP_STEPS / (time.thread_time() - start)


def _bare_rate(data: Transitions) -> float:
    import torch

    from xembody.diagnose.models import PolicySpec, make_policy

    torch.set_num_threads(1)
    torch.manual_seed(0)
    model = make_policy(PolicySpec(obs_dim=OBS_DIM))
    obs, target = torch.from_numpy(data.obs), torch.from_numpy(data.actions)
    optim = torch.optim.AdamW(model.parameters(), lr=1e-3, weight_decay=1e-4)
    rows = torch.randint(0, N, (LOOP_STEPS, 256))
    start = time.thread_time()
    for idx in rows:
        loss = ((model(obs[idx]) - target[idx]) ** 2).mean()
        optim.zero_grad(set_to_none=True)
        loss.backward()
        optim.step()
    return LOOP_STEPS / (time.thread_time() - start)


def train_loop_row() -> BenchRow:
    data = _loop_data()
    ours, bare = [], []
    for _ in range(3):
        ours.append(_train_bc_rate(data))
        bare.append(_bare_rate(data))
    return BenchRow("train loop, lowdim MLP batch 256 (1 thread)", max(ours), max(bare),
                    "bare torch loop", "steps/s (CPU time)")  # fmt: skip


def _image_step_seconds(encoder: str, batch: int, steps: int) -> float:
    """Thread CPU seconds per training step of the image policy (2 cameras, 64x64, one thread),
    the fastest of ``steps`` after a first one."""
    from xembody.diagnose.data import Transitions
    from xembody.diagnose.models import PolicySpec
    from xembody.diagnose.train import TrainConfig, train_bc

    rng = np.random.default_rng(0)
    n = 512
    data = Transitions(
        rng.standard_normal((n, 11)).astype(np.float32), rng.uniform(-1, 1, (n, 7)).astype(np.float32),
        np.full(n, "panda"), np.arange(n) // 50,
        rng.integers(0, 256, (n, 2, 3, 64, 64), dtype=np.uint8), np.ones((n, 7), dtype=bool),
    )  # fmt: skip
    spec = PolicySpec(obs_dim=11, image=True, image_size=64, cameras=2, encoder=encoder,
                      crop=8 if encoder == "conv" else 0, objects=False)  # fmt: skip
    times = []
    for k in range(steps + 1):
        start = time.thread_time()
        train_bc(data, spec, TrainConfig(steps=1, batch_size=batch, seed=k))
        times.append(time.thread_time() - start)
    return min(times[1:])


def image_step_row() -> BenchRow:
    conv = _image_step_seconds("conv", 64, 5)
    resnet = _image_step_seconds("resnet", 256, 1)
    return BenchRow("image policy train step, 1 thread (conv batch 64)", conv, resnet,
                    "resnet encoder, batch 256", "s/step (CPU time, lower is better)")  # fmt: skip


def run() -> list[BenchRow]:
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    return [train_loop_row(), image_step_row(), diagnose_row()]


if __name__ == "__main__":
    from benchmarks._table import format_table

    print(format_table(run()))
