"""Train and evaluate the policies of one diagnose run, in this process or over worker processes.

A :class:`PolicyTask` is one policy to train (its data set, spec and training config), the test
sets its offline MSE is measured on, and the closed-loop rollouts it is evaluated with. Data sets
are given as functions that make them (:data:`Source`), made when the first task needing one
starts and dropped after the last. :func:`run_policies` runs the tasks:

- ``workers == 1``: one after another in this process, each trained, then rolled out;
- ``workers > 1``: over ``workers`` spawned processes, each running torch on one thread. A worker
  trains a policy (and measures its offline MSE) or runs one rollout of a trained policy. A
  free worker takes a waiting rollout before the next training, so the rollouts of a finished
  policy run beside the training of the next ones, and the last policy's rollouts spread over
  every worker.

Every policy trains on one thread from its own seed, and every rollout runs from its own
environment seed (:func:`~xembody.diagnose.evaluate.rollout_seed`), so the weights, the MSE and
the rollouts are bit for bit the same for any number of workers.

Data sets reach the workers as ``.npy`` files (:func:`~xembody.diagnose.data.save_transitions`)
in a temporary directory, images memory-mapped: a worker reads the image batches it draws, and
the page cache holds one copy for all of them.
"""

from __future__ import annotations

import contextlib
import pickle
import shutil
import tempfile
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from xembody.diagnose.data import Transitions
from xembody.diagnose.evaluate import RolloutJob
from xembody.diagnose.failures import RolloutPhases
from xembody.diagnose.models import PolicySpec
from xembody.diagnose.train import TrainConfig
from xembody.errors import ConfigError

#: makes one data set (training data or a test set) when a task first needs it
Source = Callable[[], Transitions]


@dataclass(frozen=True)
class PolicyTask:
    """One policy: trained on ``sources[data]``, its offline MSE measured on ``sources[i]`` for
    each ``robot: i`` of ``test``, rolled out as ``rollouts`` say."""

    label: str
    data: int
    spec: PolicySpec
    config: TrainConfig
    test: dict[str, int] = field(default_factory=dict)
    rollouts: tuple[RolloutJob, ...] = ()


@dataclass(frozen=True)
class PolicyResult:
    """A trained policy's MSE ``(E, 7)`` per test episode on each test robot, and its rollouts
    (in rollout order) on each rollout robot."""

    episode_mse: dict[str, np.ndarray]
    rollouts: dict[str, list[RolloutPhases]]
    #: the trained policy (``run_policies(..., keep_models=True)``), else None
    model: Any = None


def train_and_measure(
    data: Transitions,
    spec: PolicySpec,
    config: TrainConfig,
    test: dict[str, Transitions],
    progress: str | None = None,
) -> tuple[Any, dict[str, np.ndarray]]:
    """The trained policy and its per-episode MSE on each of ``test`` (what a worker runs)."""
    from xembody.diagnose import train
    from xembody.diagnose.evaluate import episode_mse

    model = train.train_bc(data, spec, config, progress=progress)
    return model, {robot: episode_mse(model, t) for robot, t in test.items()}


def _worker_train(
    data: str, spec: PolicySpec, config: TrainConfig, test: dict[str, str]
) -> tuple[bytes, dict[str, np.ndarray]]:
    from xembody.diagnose.data import open_transitions

    model, mse = train_and_measure(
        open_transitions(data), spec, config, {r: open_transitions(p) for r, p in test.items()}
    )
    return pickle.dumps(model), mse


class _Sources:
    """Data sets made on first use and dropped after their last task (``uses`` counts them)."""

    def __init__(self, sources: Sequence[Source], tasks: Sequence[PolicyTask], root: Path | None):
        self.sources, self.root = sources, root
        self.uses = [0] * len(sources)
        for task in tasks:
            for i in {task.data, *task.test.values()}:
                self.uses[i] += 1
        self.made: dict[int, Transitions | str] = {}

    def get(self, i: int) -> Any:
        if i not in self.made:
            data = self.sources[i]()
            if self.root is None:
                self.made[i] = data
            else:
                from xembody.diagnose.data import save_transitions

                self.made[i] = str(save_transitions(data, self.root / f"data-{i}"))
        return self.made[i]

    def done(self, task: PolicyTask) -> None:
        for i in {task.data, *task.test.values()}:
            self.uses[i] -= 1
            if self.uses[i] == 0:
                made = self.made.pop(i, None)
                if isinstance(made, str):
                    shutil.rmtree(made, ignore_errors=True)


def _worker_start(warm: tuple[tuple[Any, ...], ...]) -> None:
    """A worker's start: one torch thread, then the environments ``warm`` names (built here so
    that a later rollout finds them; a failure resurfaces, with its message, in that rollout)."""
    from xembody.diagnose import evaluate

    evaluate._worker_init()
    for key in warm:
        try:
            evaluate._WORKER_ENVS[key] = evaluate.make_eval_env(*key)
        except Exception:  # the rollout that needs the env raises it again
            continue


@contextlib.contextmanager
def policy_workers(
    workers: int, warm: Sequence[tuple[Any, ...]] = ()
) -> Iterator[ProcessPoolExecutor | None]:
    """The worker processes for :func:`run_policies` (None when ``workers == 1``), started now:
    each imports torch and builds the environments of ``warm`` (:attr:`RolloutJob.env_key`
    tuples) while the caller goes on, e.g. reading the data. Shut down at the end of the block."""
    if workers < 1:
        raise ConfigError(f"workers: expected an integer >= 1, found {workers}")
    if workers == 1:
        yield None
        return
    from xembody._threads import worker_pool

    pool = worker_pool(workers, initializer=_worker_start, initargs=(tuple(warm),))
    try:
        yield pool
    finally:  # tasks not started yet are dropped (an error or an interrupt ends the run)
        pool.shutdown(wait=True, cancel_futures=True)


def run_policies(
    sources: Sequence[Source],
    tasks: Sequence[PolicyTask],
    workers: int = 1,
    *,
    image: bool = False,
    show_training: bool = True,
    on_trained: Callable[[], None] | None = None,
    on_rollout: Callable[[], None] | None = None,
    scratch: str | Path | None = None,
    keep_models: bool = False,
    pool: ProcessPoolExecutor | None = None,
) -> list[PolicyResult]:
    """Train, measure and roll out every task (see the module docstring); results in task order.

    ``show_training``: a progress bar per training (in this process only); ``on_trained`` /
    ``on_rollout``: called after each finished training / rollout. ``scratch``: where the
    workers' data files go (a temporary directory inside it; default: the system's).
    ``keep_models``: return each trained policy too (:attr:`PolicyResult.model`). ``pool``: the
    :func:`policy_workers` of ``workers`` processes to use (default: started here).
    """
    if workers < 1:
        raise ConfigError(f"workers: expected an integer >= 1, found {workers}")
    if workers == 1:
        return _run_here(sources, tasks, image, show_training, on_trained, on_rollout, keep_models)
    if scratch is not None:
        Path(scratch).mkdir(parents=True, exist_ok=True)
    with contextlib.ExitStack() as stack:
        if pool is None:
            pool = stack.enter_context(policy_workers(workers))
        assert pool is not None
        root = stack.enter_context(
            tempfile.TemporaryDirectory(prefix=".xembody-policies-", dir=scratch)
        )
        return _run_workers(
            sources, tasks, workers, image, Path(root), on_trained, on_rollout, keep_models, pool
        )


def _run_here(
    sources: Sequence[Source],
    tasks: Sequence[PolicyTask],
    image: bool,
    show_training: bool,
    on_trained: Callable[[], None] | None,
    on_rollout: Callable[[], None] | None,
    keep_models: bool,
) -> list[PolicyResult]:
    from xembody.diagnose.evaluate import RolloutPool

    made = _Sources(sources, tasks, None)
    results = []
    with RolloutPool(1) as pool:
        for task in tasks:
            model, mse = train_and_measure(
                made.get(task.data), task.spec, task.config,
                {r: made.get(i) for r, i in task.test.items()},
                task.label if show_training else None,
            )  # fmt: skip
            made.done(task)
            if on_trained is not None:
                on_trained()
            rolled = pool.run(model, task.rollouts, image=image, progress=on_rollout)
            robots = [job.robot for job in task.rollouts]
            rollouts = dict(zip(robots, rolled, strict=True))
            results.append(PolicyResult(mse, rollouts, model if keep_models else None))
    return results


def _run_workers(
    sources: Sequence[Source],
    tasks: Sequence[PolicyTask],
    workers: int,
    image: bool,
    root: Path,
    on_trained: Callable[[], None] | None,
    on_rollout: Callable[[], None] | None,
    keep_models: bool,
    pool: ProcessPoolExecutor,
) -> list[PolicyResult]:
    from concurrent.futures import FIRST_COMPLETED, Future, wait

    from xembody.diagnose.evaluate import _worker_rollout

    made = _Sources(sources, tasks, root)
    mse: dict[int, dict[str, np.ndarray]] = {}
    models: dict[int, Any] = {}
    slots: list[list[list[RolloutPhases | None]]] = [
        [[None] * job.rollouts for job in task.rollouts] for task in tasks
    ]
    trainings = deque(range(len(tasks)))
    rollouts: deque[tuple[int, int, int, bytes]] = deque()  # task, job, rollout index, model
    running: dict[Future[Any], tuple[int, int, int] | int] = {}
    while trainings or rollouts or running:
        while len(running) < workers and (rollouts or trainings):
            if rollouts:
                k, j, i, blob = rollouts.popleft()
                job = tasks[k].rollouts[j]
                running[pool.submit(_worker_rollout, blob, image, job, i)] = (k, j, i)
            else:
                k = trainings.popleft()
                task = tasks[k]
                test = {r: made.get(i) for r, i in task.test.items()}
                future = pool.submit(
                    _worker_train, made.get(task.data), task.spec, task.config, test
                )
                running[future] = k
        done, _ = wait(running, return_when=FIRST_COMPLETED)
        for finished in done:
            what = running.pop(finished)
            if isinstance(what, int):
                blob, mse[what] = finished.result()
                made.done(tasks[what])
                if keep_models:
                    models[what] = pickle.loads(blob)
                for j, job in enumerate(tasks[what].rollouts):
                    rollouts.extend((what, j, i, blob) for i in range(job.rollouts))
                if on_trained is not None:
                    on_trained()
            else:
                k, j, i = what
                rolled_out: tuple[int, RolloutPhases] = finished.result()
                slots[k][j][rolled_out[0]] = rolled_out[1]
                if on_rollout is not None:
                    on_rollout()
    results = []
    for k, task in enumerate(tasks):
        robots = [job.robot for job in task.rollouts]
        rolled: list[list[RolloutPhases]] = [[p for p in row if p is not None] for row in slots[k]]
        rollouts_k = dict(zip(robots, rolled, strict=True))
        results.append(PolicyResult(mse[k], rollouts_k, models.get(k)))
    return results


__all__ = [
    "PolicyResult",
    "PolicyTask",
    "Source",
    "policy_workers",
    "run_policies",
    "train_and_measure",
]
