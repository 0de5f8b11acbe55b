"""The pooled-vs-single behaviour-cloning transfer experiment.

Train on each robot alone, on the pool of all robots (embodiment-blind: the verdict), on the pool
with a one-hot embodiment input (an extra arm beside it: if it recovers what the blind pool loses,
the representation conflicts; if not, the policy lacks capacity or data), and leave-one-robot-out
(with two robots: the other robot's data alone, the transfer to a robot never seen). Evaluate every policy offline (action MSE per dimension on each
robot's held-out test split) and in closed loop (success over seeded rollouts in ``xembody.envs``,
each rollout classified by the phase it failed in, :mod:`xembody.diagnose.failures`).

Before training, the alignment report (:mod:`xembody.diagnose.alignment`) of the pooled training
data is written to ``diagnose.json`` and ``diagnose.txt``.

Budget: ``"steps"`` gives every policy the same gradient steps; ``"epochs"`` scales each policy's
steps with its data, ``steps * N / mean(N_single)``, so that every policy sees as many epochs as
a single-robot policy of the mean size at ``steps``. Same seed for every policy.

Training seeds (``seeds = n``): every policy is trained ``n`` times, with seeds ``seed`` to ``seed
+ n - 1``, and each is rolled out ``eval_rollouts`` times on the same episode seeds. A cell's
success counts the rollouts of all ``n`` (so its p-values count rollouts, not seeds), its offline
MSE is the mean over the ``n``, and ``seed_success`` keeps each seed's rate. The training seed
alone moves a cell's success (docs/diagnostic.md, "How to read it"), so a one-seed verdict can be
the seed's.

Low-data transfer (``target_episodes = K``): for each robot in turn as the target, the target
keeps only its first ``K`` training episodes (episode order) while the others keep theirs; the
single policy on the ``K`` episodes is compared with the pooled one (``K`` + the others') on the
target robot.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from xembody._text import format_table
from xembody.diagnose.alignment import AlignmentReport
from xembody.diagnose.data import EpisodeArrays, Transitions
from xembody.diagnose.failures import FAILURES, OUTCOMES, SHORT, RolloutPhases, count_outcomes
from xembody.diagnose.stats import (
    OfflineVerdict,
    Proportion,
    Verdict,
    offline_verdict,
    verdict,
    wilson_interval,
)
from xembody.errors import ConfigError, DatasetError

BUDGETS = ("steps", "epochs")


def default_chunk(task: str) -> int:
    """The action chunk ``task``'s policies predict by default: the task table's
    :attr:`~xembody.tasks.TaskSpec.diagnose_chunk` (1 for a task not in the table)."""
    from xembody.tasks import TASKS

    spec = TASKS.get(task)
    return 1 if spec is None else spec.diagnose_chunk


@dataclass(frozen=True)
class DiagnoseConfig:
    task: str = "Lift"
    robots: tuple[str, ...] = ("panda", "ur5e")
    obs: str = "lowdim"  # "lowdim" | "image"
    steps: int = 10000
    #: samples per gradient step; None: 256, or 64 for an image policy with the CPU encoder
    #: (recorded resolved in the results)
    batch_size: int | None = None
    #: action chunk (steps) the policies predict, temporally ensembled; None: the task's default
    #: (``default_chunk``), recorded resolved in the results
    chunk: int | None = None
    #: frames of policy features per step (1: memoryless; 2 adds the change since the last frame).
    #: The default, 2 frames of the gripper width alone, gives the policy the finger rate that
    #: the scripted experts lift on (docs/diagnostic.md, "What made pooling work")
    history: int = 2
    #: which inputs' earlier frames the policy sees (``HISTORY_INPUTS``: all, gripper)
    history_inputs: str = "gripper"
    eval_rollouts: int = 20
    episodes_per_robot: int | None = None
    seed: int = 0
    #: training seeds per policy: ``seed`` .. ``seed + seeds - 1`` (module docstring)
    seeds: int = 1
    data_dir: str | None = None
    out: str = "results"
    test_split: str = "test"
    closed_loop: bool = True
    #: train (and measure offline MSE) on successful episodes only (the usual BC filter: a failed
    #: demonstration teaches the failure); closed-loop rollouts are unaffected
    successful_only: bool = True
    #: Gaussian input noise (standardized units) during training; 0.02 measurably helps closed loop
    obs_noise: float = 0.02
    #: "steps": every policy gets ``steps``; "epochs": steps scaled with the data (module docstring)
    budget: str = "steps"
    #: also train the pooled policy with a one-hot embodiment input (reported beside the verdict)
    onehot: bool = True
    #: the kinds of policy to train (:data:`PLAN_KINDS`); None: every kind of the plan. A verdict
    #: needs "single" and "pooled"
    kinds: tuple[str, ...] | None = None
    #: processes that train the policies and run their rollouts (1: this process), each on one
    #: thread (:mod:`xembody.diagnose.policies`); the results do not depend on it
    workers: int = 1
    #: low-data transfer: the target robot keeps only its first K training episodes
    target_episodes: int | None = None
    #: how the rollout envs place the arm at reset; must match the data's episode_metadata/start
    start: str = "canonical"
    #: image policies' encoder (``models.ENCODERS``); "auto": "resnet" when training on a GPU,
    #: "conv" (CPU-sized) otherwise; recorded resolved
    encoder: str = "auto"
    #: image policies' random-crop augmentation, pixels (``PolicySpec.crop``); None: 8 with the
    #: conv encoder, 0 with resnet; recorded resolved
    crop: int | None = None
    #: torch device the policies train on: "auto" (CUDA when torch sees a GPU, else the CPU),
    #: "cpu", "cuda", "cuda:1", ...; recorded resolved. Rollouts run on the CPU
    device: str = "auto"
    #: native recordings the dataset was built from: the alignment report's tracking (commanded
    #: vs achieved motion) needs them, as xdemo stores only the achieved motion
    raw: str | None = None

    def resolved(self) -> DiagnoseConfig:
        """This config with every default that depends on the task or machine filled in: the
        chunk, the device, and for image policies the encoder, the crop and the batch size."""
        device = self.device
        if device == "auto":
            import torch

            device = "cuda" if torch.cuda.is_available() else "cpu"
        if self.obs != "image":
            return replace(self, chunk=self.policy_chunk, device=device,
                           batch_size=self.batch_size or 256)  # fmt: skip
        encoder = self.encoder
        if encoder == "auto":
            encoder = "resnet" if device.startswith("cuda") else "conv"
        conv = encoder == "conv"
        return replace(
            self, chunk=self.policy_chunk, device=device, encoder=encoder,
            crop=(8 if conv else 0) if self.crop is None else self.crop,
            batch_size=self.batch_size or (64 if conv else 256),
        )  # fmt: skip

    @property
    def policy_chunk(self) -> int:
        """``chunk``, or the task's default when it is None."""
        return default_chunk(self.task) if self.chunk is None else self.chunk


def check_start_mode(start: str, episodes: dict[str, list[EpisodeArrays]]) -> None:
    """Refuse to roll out with another start mode than the training data was recorded with."""
    for robot, eps in episodes.items():
        found = sorted({e.start for e in eps if e.start is not None})
        if found and found != [start]:
            raise DatasetError(
                f"xdemo/{robot}: episode_metadata/start is {found}, the rollouts would use "
                f"start={start!r}; pass --start {found[0]} (docs/conventions.md, 'Task geometry')"
            )


def check_task(task: str, episodes: dict[str, list[EpisodeArrays]]) -> None:
    """Refuse training data of another task than the rollouts' (the task is the second part of
    ``episode_metadata/episode_id``: ``<robot>/<task>/session_<k>/episode_<id>``)."""
    for robot, eps in episodes.items():
        found = sorted({e.episode_id.split("/")[1] for e in eps if e.episode_id.count("/") >= 3})
        if found and found != [task]:
            raise DatasetError(
                f"xdemo/{robot}: the episodes are of task {found}, the rollouts would run "
                f"{task!r}; pass --task {found[0]}, or build a dataset of one task"
            )


@dataclass(frozen=True)
class TrainingRun:
    name: str  # e.g. "panda", "pooled", "all-but-ur5e", "pooled-K30-panda"
    train_robots: tuple[str, ...]
    kind: str  # "single" | "pooled" | "pooled-onehot" | "leave-one-out"
    num_transitions: int
    mse: dict[str, list[float]] = field(default_factory=dict)  # eval robot -> per-dim MSE
    episode_mse: dict[str, list[float]] = field(default_factory=dict)  # robot -> per test episode
    success: dict[str, Proportion] = field(default_factory=dict)  # eval robot -> success
    steps: int = 0  # gradient steps this policy trained for
    epochs: float = 0.0  # steps * batch_size / num_transitions
    train_episodes: dict[str, int] = field(default_factory=dict)  # robot -> training episodes
    onehot: bool = False  # one-hot embodiment input
    target: str | None = None  # low-data transfer: the robot with few episodes
    failures: dict[str, dict[str, int]] = field(default_factory=dict)  # robot -> outcome counts
    rollouts: dict[str, list[RolloutPhases]] = field(default_factory=dict)  # robot -> each one
    #: robot -> success rate of each training seed's policy (``DiagnoseConfig.seeds``)
    seed_success: dict[str, list[float]] = field(default_factory=dict)


@dataclass(frozen=True)
class DiagnoseResult:
    config: DiagnoseConfig
    runs: tuple[TrainingRun, ...]
    verdicts: tuple[Verdict, ...]
    offline_verdicts: tuple[OfflineVerdict, ...] = ()
    alignment: AlignmentReport | None = None
    #: single vs the one-hot pooled arm (beside the verdict, not the verdict)
    onehot_verdicts: tuple[Verdict, ...] = ()

    def to_json(self) -> str:
        return json.dumps(_finite(asdict(self)), indent=2, default=float, allow_nan=False)

    def table(self) -> str:
        robots = self.config.robots
        head = (
            ["training", "steps"]
            + [f"{r} success [95% CI]" for r in robots]
            + [f"{r} MSE" for r in robots]
        )
        rows = [head]
        for run in self.runs:
            row = [f"{run.name} ({run.kind})", str(run.steps)]
            for r in robots:
                p = run.success.get(r)
                per_seed = run.seed_success.get(r, [])
                row.append(
                    "-"
                    if p is None
                    else f"{100 * p.rate:5.1f}% [{100 * p.low:.0f}-{100 * p.high:.0f}]"
                    + (
                        f" ({'/'.join(f'{100 * x:.0f}' for x in per_seed)})"
                        if len(per_seed) > 1
                        else ""
                    )
                )
            for r in robots:
                m = run.mse.get(r)
                row.append("-" if m is None else f"{float(np.mean(m)):.4f}")
            rows.append(row)
        lines = []
        if self.alignment is not None:
            lines += [self.alignment.table(), ""]
        if self.config.target_episodes is not None:
            cap = self.config.episodes_per_robot
            others = "all of theirs" if cap is None else f"their first {cap}"
            lines.append(
                f"low-data transfer: each target robot trains on its first "
                f"{self.config.target_episodes} episodes, the others on {others}"
            )
        if self.config.seeds > 1:
            lines.append(
                f"{self.config.seeds} training seeds per policy ({self.config.seed}-"
                f"{self.config.seed + self.config.seeds - 1}): success over all their rollouts "
                "(each seed's in parentheses), MSE their mean"
            )
        lines += format_table(rows)
        outcome_rows = [["training", "robot", *(SHORT[o] for o in OUTCOMES)]]
        for run in self.runs:
            for r, counts in run.failures.items():
                outcome_rows.append(
                    [f"{run.name} ({run.kind})", r, *(str(counts[o]) for o in OUTCOMES)]
                )
        if len(outcome_rows) > 1:
            lines += ["", "closed-loop outcomes (each rollout by the phase it failed in)"]
            lines += format_table(outcome_rows)
        lines.append("")
        for v in self.verdicts:
            lines.append(v.sentence())
            phases = self._phases(v.robot, "pooled")
            if phases:
                lines.append(f"  {phases}")
        lines += [v.sentence() for v in self.offline_verdicts]
        for v in self.onehot_verdicts:
            lines.append(f"one-hot arm, {v.sentence()}")
        return "\n".join(lines)

    def _phases(self, robot: str, pooled_kind: str) -> str:
        """``single failed n (...); pooled failed m (...)`` for ``robot`` (empty: no rollouts)."""
        parts = []
        for kind in ("single", pooled_kind):
            run = _find(self.runs, kind, robot)
            if run is None or robot not in run.failures:
                return ""
            counts = run.failures[robot]
            failed = sum(counts[f] for f in FAILURES)
            what = ", ".join(f"{SHORT[f]} {counts[f]}" for f in FAILURES if counts[f])
            parts.append(f"{kind} failed {failed}" + (f" ({what})" if what else ""))
        return "; ".join(parts)


def _finite(x: Any) -> Any:
    """NaN and infinities as ``null`` (strict JSON), recursively."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    return x


@dataclass(frozen=True)
class PlanItem:
    """One policy to train: on which robots (and how many episodes each), evaluated where."""

    name: str
    train_robots: tuple[str, ...]
    kind: str  # "single" | "pooled" | "pooled-onehot" | "leave-one-out"
    eval_robots: tuple[str, ...]
    onehot: bool = False
    target: str | None = None  # low-data transfer: this robot keeps only its first K episodes


#: the kinds of policy a plan holds (``PlanItem.kind``)
PLAN_KINDS = ("single", "pooled", "pooled-onehot", "leave-one-out")


def training_plan(
    robots: tuple[str, ...], *, onehot: bool = False, target_episodes: int | None = None
) -> list[PlanItem]:
    """The policies of one experiment (see the module docstring)."""
    if target_episodes is not None:
        plan = []
        for t in robots:
            k = target_episodes
            plan.append(PlanItem(f"{t}-K{k}", (t,), "single", (t,), target=t))
            plan.append(PlanItem(f"pooled-K{k}-{t}", robots, "pooled", (t,), target=t))
            if onehot:
                plan.append(
                    PlanItem(f"pooled+onehot-K{k}-{t}", robots, "pooled-onehot", (t,), True, t)
                )
        return plan
    plan = [PlanItem(r, (r,), "single", (r,)) for r in robots]
    plan.append(PlanItem("pooled", robots, "pooled", robots))
    if onehot:
        plan.append(PlanItem("pooled+onehot", robots, "pooled-onehot", robots, onehot=True))
    if len(robots) >= 2:
        plan += [
            PlanItem(f"all-but-{r}", tuple(x for x in robots if x != r), "leave-one-out", (r,))
            for r in robots
        ]
    return plan


def budget_steps(budget: str, steps: int, transitions: int, reference: float) -> int:
    """Gradient steps of a policy trained on ``transitions``: ``steps`` (budget ``"steps"``) or
    ``steps * transitions / reference`` (``"epochs"``; ``reference``: mean single-robot size)."""
    if budget == "steps":
        return steps
    if budget == "epochs":
        return max(1, round(steps * transitions / reference))
    raise ConfigError(f"budget: expected one of {BUDGETS}, found {budget!r}")


def onehot_vector(robot: str, robots: Sequence[str]) -> np.ndarray:
    """The one-hot embodiment input ``(len(robots),)`` in the run's robot order."""
    v = np.zeros(len(robots), dtype=np.float32)
    v[list(robots).index(robot)] = 1.0
    return v


def with_onehot(data: Transitions, robots: Sequence[str]) -> Transitions:
    """``data`` with the one-hot embodiment of each transition appended to its features."""
    hot = (data.embodiment[:, None] == np.asarray(robots)[None, :]).astype(np.float32)
    return replace(data, obs=np.concatenate([data.obs, hot], axis=1))


def alignment_inputs(
    episodes: dict[str, list[EpisodeArrays]],
) -> dict[str, tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]]:
    """``{robot: (states, first-object positions, actions)}`` for :func:`alignment_report`; the
    actions are the training targets (:attr:`EpisodeArrays.targets`), so the report's action
    distribution is the one the policies are fit to (the executed steps)."""
    return {
        r: ([e.state for e in eps], [e.object_state[:, :3] for e in eps], [e.targets for e in eps])
        for r, eps in episodes.items()
    }


def target_selection(episodes: Sequence[EpisodeArrays], k: int, where: str) -> list[EpisodeArrays]:
    """The first ``k`` episodes (already in episode order); an error names ``where`` if fewer."""
    if len(episodes) < k:
        raise DatasetError(
            f"{where}: target_episodes: expected at least {k} training episodes, found "
            f"{len(episodes)}"
        )
    return list(episodes[:k])


def run_diagnostic(config: DiagnoseConfig, *, progress: bool = True) -> DiagnoseResult:
    """Run the whole experiment and write JSON, the table and a bar chart into ``config.out``.

    ``progress``: progress bars of the training and the rollouts (:mod:`xembody._progress`).
    With ``config.workers > 1`` the workers start first and build the rollout environments
    while this process reads the data."""
    from xembody.diagnose.policies import policy_workers
    from xembody.rlds.locate import locate

    if config.budget not in BUDGETS:
        raise ConfigError(f"budget: expected one of {BUDGETS}, found {config.budget!r}")
    unknown = sorted(set(config.kinds or ()) - set(PLAN_KINDS))
    if unknown or config.kinds == ():
        raise ConfigError(
            f"kinds: expected a non-empty subset of {', '.join(PLAN_KINDS)}, found "
            f"{', '.join(unknown) or 'none'}"
        )
    for name in ("xdemo/all", *(f"xdemo/{r}" for r in config.robots)):
        locate(name, config.data_dir)  # a missing dataset: an error before any worker starts
    config = config.resolved()  # the results record what was used
    warm = [
        (config.task, r, None, None, config.start)  # RolloutJob.env_key of a lowdim rollout
        for r in config.robots
        if config.closed_loop and config.obs != "image"
    ]
    with policy_workers(config.workers, warm) as pool:
        return _run_diagnostic(config, progress, pool)


def _run_diagnostic(config: DiagnoseConfig, progress: bool, pool: Any) -> DiagnoseResult:
    from xembody._progress import progress_bar
    from xembody.diagnose.alignment import alignment_report
    from xembody.diagnose.data import load_episodes, transitions_from_episodes
    from xembody.diagnose.evaluate import RolloutJob
    from xembody.diagnose.models import PolicySpec
    from xembody.diagnose.policies import PolicyTask, Source, run_policies
    from xembody.diagnose.train import TrainConfig

    assert config.batch_size is not None  # resolved
    chunk = config.policy_chunk
    image = config.obs == "image"
    robots = config.robots

    def load(name: str, split: str, **kw: Any) -> list[EpisodeArrays]:
        return load_episodes(name, split, data_dir=config.data_dir, image=image, **kw)

    keep = {"max_episodes": config.episodes_per_robot, "successful_only": config.successful_only}
    single_train = {r: load(f"xdemo/{r}", "train", **keep) for r in robots}
    pooled_all = {r: load("xdemo/all", "train", embodiments=[r], **keep) for r in robots}
    # offline MSE measures imitation of what was trained on: with successful_only, the test
    # split's failed (deliberately perturbed) episodes are left out of it too
    test = {
        r: transitions_from_episodes(
            load(f"xdemo/{r}", config.test_split, successful_only=config.successful_only),
            chunk,
            config.history,
            config.history_inputs,
            objects=not image,
        )
        for r in robots
    }
    if config.closed_loop:
        check_task(config.task, single_train)
        check_task(config.task, pooled_all)
        check_start_mode(config.start, single_train)
    K = config.target_episodes
    if K is not None:
        for r in robots:
            target_selection(single_train[r], K, f"xdemo/{r} train")
    from xembody.diagnose.alignment import tracking_from_recordings

    tracked = None
    if config.raw is not None:
        tracked = {r: tracking_from_recordings(config.raw, r, max_episodes=100) for r in robots}
    report = alignment_report(alignment_inputs(pooled_all), tracked=tracked)
    out = Path(config.out)
    write_outputs(DiagnoseResult(config, (), (), (), report), out, plot=False)

    single_sizes = {r: sum(e.acted for e in eps) for r, eps in single_train.items()}
    reference = float(np.mean(list(single_sizes.values())))
    first = single_train[robots[0]][0]
    image_size = None if first.images is None else int(first.images.shape[-1])
    cameras = 1 if first.images is None else int(first.images.shape[1])
    plan = [
        item
        for item in training_plan(robots, onehot=config.onehot, target_episodes=K)
        if config.kinds is None or item.kind in config.kinds
    ]
    seeds = range(config.seed, config.seed + config.seeds)

    def item_episodes(item: PlanItem) -> list[EpisodeArrays]:
        if item.kind == "single":
            r = item.train_robots[0]
            return single_train[r] if K is None else single_train[r][:K]
        return [
            e
            for r in item.train_robots
            for e in (pooled_all[r][:K] if r == item.target else pooled_all[r])
        ]

    def item_data(item: PlanItem) -> Transitions:
        data = transitions_from_episodes(
            item_episodes(item), chunk, config.history, config.history_inputs, objects=not image
        )
        return with_onehot(data, robots) if item.onehot else data

    def test_data(robot: str, hot: bool) -> Transitions:
        return with_onehot(test[robot], robots) if hot else test[robot]

    # the data sets: each plan item's training data, then each robot's test set (plain, one-hot)
    sources: list[Source] = [functools.partial(item_data, item) for item in plan]
    test_index = {}
    for r in robots:
        for hot in (False, True):
            test_index[r, hot] = len(sources)
            sources.append(functools.partial(test_data, r, hot))
    tasks: list[PolicyTask] = []
    sizes: list[tuple[int, int]] = []  # per item: transitions, gradient steps
    for k, item in enumerate(plan):
        eps = item_episodes(item)
        n = sum(e.acted for e in eps)
        steps = budget_steps(config.budget, config.steps, n, reference)
        sizes.append((n, steps))
        one = transitions_from_episodes(
            eps[:1], chunk, config.history, config.history_inputs, objects=not image
        )
        spec = PolicySpec(
            obs_dim=one.obs.shape[1] + (len(robots) if item.onehot else 0), chunk=chunk,
            history=config.history, history_inputs=config.history_inputs, image=image,
            cameras=cameras, objects=not image, image_size=image_size or 64,
            crop=config.crop or 0, encoder=config.encoder if image else "conv",
        )  # fmt: skip
        jobs = tuple(
            RolloutJob(
                config.task, r, config.eval_rollouts, config.seed,
                tuple(map(float, onehot_vector(r, robots))) if item.onehot else None,
                image_size, start=config.start,
            )
            for r in (item.eval_robots if config.closed_loop else ())
        )  # fmt: skip
        for seed in seeds:
            tasks.append(
                PolicyTask(
                    label=f"train {item.name}" + (f" seed {seed}" if config.seeds > 1 else ""),
                    data=k,
                    spec=spec,
                    config=TrainConfig(
                        steps=steps,
                        batch_size=config.batch_size,
                        device=config.device,
                        seed=seed,
                        obs_noise=config.obs_noise,
                    ),
                    test={r: test_index[r, item.onehot] for r in robots},
                    rollouts=jobs,
                )
            )
    total = sum(len(item.eval_robots) for item in plan) * config.eval_rollouts * config.seeds
    bar = progress_bar(
        total if config.closed_loop else 0, "rollouts", "ep", enabled=progress, leave=False
    )
    trained = progress_bar(
        len(tasks), "policies", "policy", enabled=progress and config.workers > 1, leave=False
    )
    results = run_policies(
        sources, tasks, config.workers, image=image,
        show_training=progress and config.workers == 1,
        on_trained=lambda: trained.update(1), on_rollout=lambda: bar.update(1), scratch=out,
        pool=pool,
    )  # fmt: skip
    trained.close()
    bar.close()
    runs: list[TrainingRun] = []
    for k, item in enumerate(plan):
        n, steps = sizes[k]
        seeded = results[k * config.seeds : (k + 1) * config.seeds]
        per_episode = {r: np.mean([s.episode_mse[r] for s in seeded], axis=0) for r in test}
        success: dict[str, Proportion] = {}
        failures: dict[str, dict[str, int]] = {}
        phases: dict[str, list[RolloutPhases]] = {}
        seed_success: dict[str, list[float]] = {}
        for r in seeded[0].rollouts:
            rs = [p for s in seeded for p in s.rollouts[r]]
            counts = count_outcomes(p.outcome for p in rs)
            success[r] = wilson_interval(counts["success"], len(rs))
            failures[r], phases[r] = counts, rs
            seed_success[r] = [
                float(np.mean([p.outcome == "success" for p in s.rollouts[r]])) for s in seeded
            ]
        eps = item_episodes(item)
        runs.append(
            TrainingRun(
                name=item.name,
                train_robots=item.train_robots,
                kind=item.kind,
                num_transitions=n,
                mse={r: e.mean(axis=0).tolist() for r, e in per_episode.items()},
                episode_mse={r: e.mean(axis=1).tolist() for r, e in per_episode.items()},
                success=success,
                steps=steps,
                epochs=steps * config.batch_size / n,
                train_episodes={
                    r: sum(1 for e in eps if e.embodiment == r) for r in item.train_robots
                },
                onehot=item.onehot,
                target=item.target,
                failures=failures,
                rollouts=phases,
                seed_success=seed_success,
            )
        )
    verdicts, offline, onehot = _verdicts(runs, robots)
    result = DiagnoseResult(config, tuple(runs), verdicts, offline, report, onehot)
    write_outputs(result, out)
    return result


def _find(runs: Sequence[TrainingRun], kind: str, robot: str) -> TrainingRun | None:
    """The run of ``kind`` compared for ``robot``: in a low-data-transfer run, the one whose target
    it is; otherwise the single-robot run on it, or the (one) pooled run of that kind."""
    low_data = any(run.target is not None for run in runs)
    for run in runs:
        if run.kind != kind:
            continue
        if low_data and run.target != robot:
            continue
        if not low_data and kind == "single" and run.train_robots != (robot,):
            continue
        return run
    return None


def _seed_counts(run: TrainingRun, robot: str) -> list[tuple[int, int]]:
    """``(successes, rollouts)`` of each training seed's policy on ``robot`` (its rollouts are
    stored seed after seed, the same number each)."""
    rollouts = run.rollouts[robot]
    per = len(rollouts) // max(1, len(run.seed_success.get(robot, ())))
    chunks = [rollouts[i : i + per] for i in range(0, len(rollouts), per)] if per else []
    return [(sum(p.outcome == "success" for p in c), len(c)) for c in chunks]


def _verdicts(
    runs: Sequence[TrainingRun], robots: Sequence[str]
) -> tuple[tuple[Verdict, ...], tuple[OfflineVerdict, ...], tuple[Verdict, ...]]:
    """Per robot: single vs embodiment-blind pooled (closed loop and offline), single vs one-hot
    pooled (see :func:`_find` for which runs)."""
    verdicts, offline, onehot = [], [], []
    for r in robots:
        single, pooled, hot = (_find(runs, k, r) for k in ("single", "pooled", "pooled-onehot"))
        if single is None or pooled is None:
            continue
        if r in single.success and r in pooled.success:
            counts = (_seed_counts(single, r), _seed_counts(pooled, r))
            verdicts.append(verdict(r, single.success[r], pooled.success[r], seed_counts=counts))
        offline.append(offline_verdict(r, single.episode_mse[r], pooled.episode_mse[r]))
        if hot is not None and r in single.success and r in hot.success:
            counts = (_seed_counts(single, r), _seed_counts(hot, r))
            onehot.append(verdict(r, single.success[r], hot.success[r], seed_counts=counts))
    return tuple(verdicts), tuple(offline), tuple(onehot)


def write_outputs(result: DiagnoseResult, out: Path, *, plot: bool = True) -> None:
    """``diagnose.json``, ``diagnose.txt`` and (``plot``) ``diagnose.png`` (success bars with 95%
    CIs)."""
    from xembody._atomic import atomic_write_text

    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "diagnose.json", result.to_json())
    atomic_write_text(out / "diagnose.txt", result.table() + "\n")
    if plot:
        plot_success(result, out / "diagnose.png")


def plot_success(result: DiagnoseResult, path: Path) -> None:
    import matplotlib

    from xembody._atomic import atomic_save_figure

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
    atomic_save_figure(fig, path, dpi=120)
    plt.close(fig)


__all__ = [
    "BUDGETS",
    "PLAN_KINDS",
    "DiagnoseConfig",
    "DiagnoseResult",
    "PlanItem",
    "TrainingRun",
    "budget_steps",
    "default_chunk",
    "onehot_vector",
    "run_diagnostic",
    "target_selection",
    "training_plan",
    "with_onehot",
]
