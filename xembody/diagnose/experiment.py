"""The pooled-vs-single behaviour-cloning transfer experiment.

Train on robot A only, on robot B only, on the pool A+B (and, with more than two robots,
leave-one-robot-out); evaluate every policy offline (action MSE per dimension on each robot's
held-out test split) and in closed loop (success over seeded rollouts in ``xembody.envs``). Every
configuration gets the same number of gradient steps and the same seed.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from xembody.diagnose.data import Transitions
from xembody.diagnose.stats import OfflineVerdict, Proportion, Verdict, offline_verdict, verdict


@dataclass(frozen=True)
class DiagnoseConfig:
    task: str = "Lift"
    robots: tuple[str, ...] = ("panda", "ur5e")
    obs: str = "lowdim"  # "lowdim" | "image"
    steps: int = 10000
    batch_size: int = 256
    chunk: int = 1
    eval_rollouts: int = 20
    episodes_per_robot: int | None = None
    seed: int = 0
    data_dir: str | None = None
    out: str = "results"
    test_split: str = "test"
    closed_loop: bool = True
    #: train (and measure offline MSE) on successful episodes only (the usual BC filter: a failed
    #: demonstration teaches the failure); closed-loop rollouts are unaffected
    successful_only: bool = True
    #: Gaussian input noise (standardized units) during training; 0.02 measurably helps closed loop
    obs_noise: float = 0.02


@dataclass(frozen=True)
class TrainingRun:
    name: str  # e.g. "panda", "pooled", "all-but-ur5e"
    train_robots: tuple[str, ...]
    kind: str  # "single" | "pooled" | "leave-one-out"
    num_transitions: int
    mse: dict[str, list[float]] = field(default_factory=dict)  # eval robot -> per-dim MSE
    episode_mse: dict[str, list[float]] = field(default_factory=dict)  # robot -> per test episode
    success: dict[str, Proportion] = field(default_factory=dict)  # eval robot -> success


@dataclass(frozen=True)
class DiagnoseResult:
    config: DiagnoseConfig
    runs: tuple[TrainingRun, ...]
    verdicts: tuple[Verdict, ...]
    offline_verdicts: tuple[OfflineVerdict, ...] = ()

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2, default=float)

    def table(self) -> str:
        robots = self.config.robots
        head = (
            ["training"] + [f"{r} success [95% CI]" for r in robots] + [f"{r} MSE" for r in robots]
        )
        rows = [head]
        for run in self.runs:
            row = [f"{run.name} ({run.kind})"]
            for r in robots:
                p = run.success.get(r)
                row.append(
                    "-"
                    if p is None
                    else f"{100 * p.rate:5.1f}% [{100 * p.low:.0f}-{100 * p.high:.0f}]"
                )
            for r in robots:
                m = run.mse.get(r)
                row.append("-" if m is None else f"{float(np.mean(m)):.4f}")
            rows.append(row)
        widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
        lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
        lines.insert(1, "  ".join("-" * w for w in widths))
        lines.append("")
        lines += [v.sentence() for v in self.verdicts]
        lines += [v.sentence() for v in self.offline_verdicts]
        return "\n".join(lines)


def training_plan(robots: tuple[str, ...]) -> list[tuple[str, tuple[str, ...], str]]:
    plan: list[tuple[str, tuple[str, ...], str]] = [(r, (r,), "single") for r in robots]
    plan.append(("pooled", tuple(robots), "pooled"))
    if len(robots) > 2:
        plan += [
            (f"all-but-{r}", tuple(x for x in robots if x != r), "leave-one-out") for r in robots
        ]
    return plan


def run_diagnostic(config: DiagnoseConfig) -> DiagnoseResult:
    """Run the whole experiment and write JSON, the table and a bar chart into ``config.out``."""
    from tqdm import tqdm

    from xembody.diagnose.data import load_transitions
    from xembody.diagnose.evaluate import closed_loop_success, episode_mse, policy_fn
    from xembody.diagnose.models import PolicySpec
    from xembody.diagnose.train import TrainConfig, train_bc

    image = config.obs == "image"

    def load(name: str, split: str, **kw: Any) -> Transitions:
        return load_transitions(
            name, split, data_dir=config.data_dir, chunk=config.chunk, image=image, **kw
        )

    keep = {"max_episodes": config.episodes_per_robot, "successful_only": config.successful_only}
    single_train = {r: load(f"xdemo/{r}", "train", **keep) for r in config.robots}
    pooled_all = {r: load("xdemo/all", "train", embodiments=[r], **keep) for r in config.robots}
    # offline MSE measures imitation of what was trained on: with successful_only, the test
    # split's failed (deliberately perturbed) episodes are left out of it too
    test = {
        r: load(f"xdemo/{r}", config.test_split, successful_only=config.successful_only)
        for r in config.robots
    }
    first = single_train[config.robots[0]]
    spec = PolicySpec(
        obs_dim=first.obs.shape[1],
        chunk=config.chunk,
        image=image,
        cameras=1
        if single_train[config.robots[0]].images is None
        else single_train[config.robots[0]].images.shape[1],  # type: ignore[union-attr]
    )
    train_cfg = TrainConfig(
        steps=config.steps,
        batch_size=config.batch_size,
        seed=config.seed,
        obs_noise=config.obs_noise,
    )
    plan = training_plan(config.robots)
    runs: list[TrainingRun] = []
    eval_pairs = sum(len(_eval_robots(kind, robots, config.robots)) for _, robots, kind in plan)
    bar = tqdm(
        total=eval_pairs * config.eval_rollouts if config.closed_loop else 0,
        desc="rollouts",
        leave=False,
    )
    for name, train_robots, kind in plan:
        data = (
            single_train[train_robots[0]]
            if kind == "single"
            else _concat([pooled_all[r] for r in train_robots])
        )
        model = train_bc(data, spec, train_cfg, progress=f"train {name}")
        per_episode = {r: episode_mse(model, test[r]) for r in config.robots}
        mse = {r: e.mean(axis=0).tolist() for r, e in per_episode.items()}
        ep_mse = {r: e.mean(axis=1).tolist() for r, e in per_episode.items()}
        success: dict[str, Proportion] = {}
        if config.closed_loop:
            act = policy_fn(model, image=image)
            for r in _eval_robots(kind, train_robots, config.robots):
                success[r] = closed_loop_success(
                    act, config.task, r, rollouts=config.eval_rollouts, seed=config.seed,
                    progress=lambda: bar.update(1),
                )  # fmt: skip
        runs.append(TrainingRun(name, train_robots, kind, len(data), mse, ep_mse, success))
    bar.close()
    verdicts = []
    pooled = next(r for r in runs if r.kind == "pooled")
    for run in runs:
        if run.kind == "single":
            r = run.train_robots[0]
            if r in run.success and r in pooled.success:
                verdicts.append(verdict(r, run.success[r], pooled.success[r]))
    offline = tuple(
        offline_verdict(run.train_robots[0], run.episode_mse[run.train_robots[0]],
                        pooled.episode_mse[run.train_robots[0]])
        for run in runs
        if run.kind == "single"
    )  # fmt: skip
    result = DiagnoseResult(config, tuple(runs), tuple(verdicts), offline)
    write_outputs(result, Path(config.out))
    return result


def _eval_robots(
    kind: str, train_robots: tuple[str, ...], robots: tuple[str, ...]
) -> tuple[str, ...]:
    if kind == "leave-one-out":
        return tuple(r for r in robots if r not in train_robots)
    return train_robots


def _concat(parts: list[Transitions]) -> Transitions:
    offsets = np.cumsum([0] + [p.num_episodes for p in parts[:-1]])
    return Transitions(
        np.concatenate([p.obs for p in parts]),
        np.concatenate([p.actions for p in parts]),
        np.concatenate([p.embodiment for p in parts]),
        np.concatenate([p.episode + o for p, o in zip(parts, offsets, strict=True)]),
        None if parts[0].images is None else np.concatenate([p.images for p in parts]),
    )


def write_outputs(result: DiagnoseResult, out: Path) -> None:
    """``diagnose.json``, ``diagnose.txt`` and ``diagnose.png`` (success bars with 95% CIs)."""
    from xembody._atomic import atomic_write_text

    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "diagnose.json", result.to_json())
    atomic_write_text(out / "diagnose.txt", result.table() + "\n")
    plot_success(result, out / "diagnose.png")


def plot_success(result: DiagnoseResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robots = result.config.robots
    runs = [r for r in result.runs if r.success]
    fig, ax = plt.subplots(figsize=(1.8 + 1.6 * len(robots), 3.6))
    width = 0.8 / max(len(runs), 1)
    for k, run in enumerate(runs):
        xs, ys, lo, hi = [], [], [], []
        for i, robot in enumerate(robots):
            p = run.success.get(robot)
            if p is None:
                continue
            xs.append(i + (k - (len(runs) - 1) / 2) * width)
            ys.append(100 * p.rate)
            lo.append(100 * (p.rate - p.low))
            hi.append(100 * (p.high - p.rate))
        ax.bar(xs, ys, width, yerr=[lo, hi], capsize=3, label=f"{run.name}")
    ax.set_xticks(range(len(robots)), robots)
    ax.set_ylabel("closed-loop success (%)")
    ax.set_ylim(0, 105)
    ax.set_title(f"{result.config.task}: single vs pooled BC ({result.config.obs})")
    if runs:
        ax.legend(fontsize=7, loc="lower right")
    else:
        ax.text(0.5, 0.5, "no closed-loop evaluation", ha="center", transform=ax.transAxes)
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)


__all__ = ["DiagnoseConfig", "DiagnoseResult", "TrainingRun", "run_diagnostic", "training_plan"]
