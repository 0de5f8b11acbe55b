"""Offline (action MSE per dimension) and closed-loop (success rate, failure phase) evaluation."""

from __future__ import annotations

import pickle
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from xembody.diagnose.data import Transitions
from xembody.diagnose.failures import RolloutPhases, classify_rollout
from xembody.diagnose.models import ACTION_DIM, policy_features, with_history
from xembody.diagnose.stats import Proportion, wilson_interval
from xembody.errors import ConfigError

#: Rollout seeds start here, far from the seeds demonstrations are collected with.
EVAL_SEED_OFFSET = 1_000_000


def clip_action(a: np.ndarray) -> np.ndarray:
    """Clip ``(..., 7)`` scaled actions to what the environment accepts: [-1, 1], gripper [0, 1]."""
    out = np.clip(a, -1.0, 1.0)
    out[..., 6] = np.clip(out[..., 6], 0.0, 1.0)
    return out


@torch.no_grad()
def squared_errors(model: torch.nn.Module, data: Transitions, batch: int = 4096) -> np.ndarray:
    """Squared error ``(N, 7)`` of the first predicted action, clipped as executed, per transition."""
    errs = []
    for start in range(0, len(data), batch):
        obs = torch.from_numpy(data.obs[start : start + batch])
        # a copy: the images may be a read-only memory map (open_transitions)
        imgs = (
            None
            if data.images is None
            else torch.from_numpy(np.array(data.images[start : start + batch]))
        )
        pred = clip_action(model(obs, imgs)[:, :ACTION_DIM].numpy())
        errs.append((pred - data.actions[start : start + batch, :ACTION_DIM]) ** 2)
    return np.concatenate(errs)


def offline_mse(model: torch.nn.Module, data: Transitions) -> np.ndarray:
    """Mean squared error per action dimension ``(7,)`` of the first predicted action."""
    return squared_errors(model, data).mean(axis=0)


def episode_mse(model: torch.nn.Module, data: Transitions) -> np.ndarray:
    """Mean squared error ``(E, 7)`` per test episode (the unit of the paired comparison)."""
    err = squared_errors(model, data)
    episodes = np.unique(data.episode)
    return np.stack([err[data.episode == e].mean(axis=0) for e in episodes])


class ChunkEnsemble:
    """Temporal ensembling of action chunks: the action for step t averages every chunk that
    predicted it, weighted ``exp(-m * age)`` (ACT's scheme). Call :meth:`reset` per episode."""

    def __init__(self, chunk: int, m: float = 0.1) -> None:
        self.chunk, self.m = chunk, m
        self.reset()

    def reset(self) -> None:
        self.t = 0
        self.pending: list[tuple[int, np.ndarray]] = []  # (start step, (chunk, 7))

    def __call__(self, chunk_actions: np.ndarray) -> np.ndarray:
        self.pending = [(s, c) for s, c in self.pending if s + self.chunk > self.t]
        self.pending.append((self.t, chunk_actions.reshape(self.chunk, ACTION_DIM)))
        preds = np.stack([c[self.t - s] for s, c in self.pending])  # oldest first
        w = np.exp(-self.m * np.arange(len(preds)))
        self.t += 1
        return (w[:, None] * preds).sum(0) / w.sum()


def policy_fn(
    model: torch.nn.Module, image: bool = False, extra: np.ndarray | None = None
) -> Callable[[dict], np.ndarray]:
    """Wrap a model as ``obs dict -> scaled action (7,)``, clipped; a chunk model's predictions
    are temporally ensembled (the returned function has ``reset()`` for each new episode).
    ``extra`` ``(E,)`` is appended to the policy features (e.g. a one-hot embodiment input). A
    model whose spec has ``history > 1`` sees the episode's earlier frames as in training
    (:func:`~xembody.diagnose.models.with_history`); ``reset()`` forgets them. An output no
    training sample supervised (the model's ``learnt`` buffer) commands zero motion."""
    spec = getattr(model, "spec", None)
    chunk = int(getattr(spec, "chunk", 1))
    history = int(getattr(spec, "history", 1))
    history_inputs = str(getattr(spec, "history_inputs", "all"))
    objects = bool(getattr(spec, "objects", True))
    ensemble = ChunkEnsemble(chunk) if chunk > 1 else None
    tail = None if extra is None else np.asarray(extra, dtype=np.float32).reshape(1, -1)
    past: list[np.ndarray] = []  # this episode's policy features, the last ``history`` frames
    learnt = getattr(model, "learnt", None)
    keep = None if learnt is None or bool(learnt.all()) else learnt.numpy().astype(np.float64)

    @torch.no_grad()
    def act(obs: dict) -> np.ndarray:
        seen = obs["object_state"][None] if objects else obs["object_state"][None, :0]
        x = policy_features(obs["state"][None], seen)
        if history > 1:
            past[:] = [*past, x][-history:]
            frames = np.concatenate([past[0]] * (history - len(past)) + past)
            x = with_history(frames, history, history_inputs)[-1:]
        if tail is not None:
            x = np.concatenate([x, tail], axis=1)
        imgs = None
        if image:
            cams = [obs["image"]] + ([obs["wrist_image"]] if "wrist_image" in obs else [])
            imgs = torch.from_numpy(np.stack(cams)[None].transpose(0, 1, 4, 2, 3).copy())
        out = model(torch.from_numpy(x), imgs)[0].numpy().astype(np.float64)
        if keep is not None:
            out = out * keep
        a = out[:ACTION_DIM] if ensemble is None else ensemble(out)
        return clip_action(a).astype(np.float32)

    def reset() -> None:
        past.clear()
        if ensemble is not None:
            ensemble.reset()

    act.reset = reset  # type: ignore[attr-defined]
    return act


def rollout_seed(seed: int, index: int) -> int:
    """The environment seed of rollout ``index`` of an evaluation with ``seed``."""
    return EVAL_SEED_OFFSET + seed * 10_000 + index


def make_eval_env(
    task: str,
    robot: str,
    image_size: int | None = None,
    horizon: int | None = None,
    start: str = "canonical",
) -> Any:
    """The users' environment: ``xembody.envs.make`` (lowdim unless ``image_size``), placed at
    reset as the training data was (``start``, docs/conventions.md "Task geometry")."""
    from xembody import envs

    kwargs: dict = {"obs_mode": "lowdim"} if image_size is None else {"image_size": image_size}
    if horizon is not None:
        kwargs["horizon"] = horizon
    return envs.make(task, robot, start=start, **kwargs)


@dataclass(frozen=True)
class RolloutTrace:
    """What one closed-loop episode observed and did: ``T + 1`` observations, ``T`` actions."""

    tcp: np.ndarray  # (T + 1, 3) state TCP position, canonical frame (m)
    quat: np.ndarray  # (T + 1, 4) state TCP orientation, canonical frame (xyzw)
    obj: np.ndarray  # (T + 1, 3) first object's position (m)
    obj_quat: np.ndarray  # (T + 1, 4) first object's orientation (xyzw)
    width: np.ndarray  # (T + 1,) state gripper width (m)
    actions: np.ndarray  # (T, 7) the scaled common actions sent
    success: bool  # the env reported success at some step


def trace_rollout(env: Any, act: Callable[[dict], np.ndarray], env_seed: int) -> RolloutTrace:
    """One seeded episode of ``act`` in ``env``, every step kept."""
    obs, info = env.reset(seed=env_seed)
    getattr(act, "reset", lambda: None)()
    tcp, obj, actions = [obs["state"][:3]], [obs["object_state"][:3]], []
    quat, width = [obs["state"][3:7]], [obs["state"][7]]
    obj_quat = [obs["object_state"][3:7]]
    done = success = False
    while not done:
        a = act(obs)
        obs, _, terminated, truncated, info = env.step(a)
        actions.append(a)
        tcp.append(obs["state"][:3])
        quat.append(obs["state"][3:7])
        obj.append(obs["object_state"][:3])
        obj_quat.append(obs["object_state"][3:7])
        width.append(obs["state"][7])
        success = success or bool(info.get("success", False))
        done = terminated or truncated
    return RolloutTrace(
        np.stack(tcp), np.stack(quat), np.stack(obj), np.stack(obj_quat), np.array(width),
        np.stack(actions), success,
    )  # fmt: skip


def run_rollout(env: Any, act: Callable[[dict], np.ndarray], env_seed: int) -> RolloutPhases:
    """One seeded episode of ``act`` in ``env``, classified from what it observed."""
    t = trace_rollout(env, act, env_seed)
    return classify_rollout(t.tcp, t.obj, t.actions, t.success, width=t.width)


@dataclass(frozen=True)
class RolloutJob:
    """``rollouts`` seeded episodes of one policy on one robot."""

    task: str
    robot: str
    rollouts: int
    seed: int = 0
    extra: tuple[float, ...] | None = None  # appended to the policy features
    image_size: int | None = None  # None: lowdim
    horizon: int | None = None  # None: the task's
    start: str = "canonical"  # how the env places the arm at reset

    @property
    def env_key(self) -> tuple[str, str, int | None, int | None, str]:
        """The arguments of :func:`make_eval_env` (one env per key is reused)."""
        return (self.task, self.robot, self.image_size, self.horizon, self.start)


#: per worker process: environments by RolloutJob.env_key, the last model
_WORKER_ENVS: dict[tuple, Any] = {}
_WORKER_MODEL: list[tuple[bytes, torch.nn.Module]] = []


def _worker_init() -> None:
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    torch.set_num_threads(1)


def _worker_rollout(
    model_bytes: bytes, image: bool, job: RolloutJob, index: int
) -> tuple[int, RolloutPhases]:
    if not _WORKER_MODEL or _WORKER_MODEL[0][0] != model_bytes:
        _WORKER_MODEL[:] = [(model_bytes, pickle.loads(model_bytes))]
    model = _WORKER_MODEL[0][1]
    key = job.env_key
    if key not in _WORKER_ENVS:
        _WORKER_ENVS[key] = make_eval_env(*key)
    act = policy_fn(model, image=image, extra=None if job.extra is None else np.array(job.extra))
    return index, run_rollout(_WORKER_ENVS[key], act, rollout_seed(job.seed, index))


class RolloutPool:
    """Closed-loop rollouts over ``workers`` processes (``1``: in this process).

    Each worker builds its own environments (once per task and robot) and runs torch on one
    thread; rollout ``i`` of a job
    always uses the environment seed :func:`rollout_seed` ``(seed, i)``, so the results are the
    same for any number of workers. Use as a context manager.
    """

    def __init__(self, workers: int = 1) -> None:
        if workers < 1:
            raise ConfigError(f"workers: expected an integer >= 1, found {workers}")
        self.workers = workers
        self._pool: Any = None
        self._envs: dict[tuple, Any] = {}  # workers == 1: this process's environments

    def __enter__(self) -> RolloutPool:
        if self.workers > 1:
            from xembody._threads import worker_pool

            self._pool = worker_pool(self.workers, initializer=_worker_init)
        return self

    def __exit__(self, *exc: object) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def run(
        self,
        model: torch.nn.Module,
        jobs: Sequence[RolloutJob],
        *,
        image: bool = False,
        progress: Callable[[], None] | None = None,
    ) -> list[list[RolloutPhases]]:
        """Every job's rollouts, in rollout order."""
        if self._pool is None:
            torch.set_num_threads(1)  # as in a worker: the same arithmetic, the same results
            out = []
            for job in jobs:
                key = job.env_key
                if key not in self._envs:
                    self._envs[key] = make_eval_env(*key)
                extra = None if job.extra is None else np.array(job.extra)
                act = policy_fn(model, image=image, extra=extra)
                results = []
                for i in range(job.rollouts):
                    results.append(run_rollout(self._envs[key], act, rollout_seed(job.seed, i)))
                    if progress is not None:
                        progress()
                out.append(results)
            return out
        from concurrent.futures import as_completed

        blob = pickle.dumps(model)
        futures = {
            self._pool.submit(_worker_rollout, blob, image, job, i): k
            for k, job in enumerate(jobs)
            for i in range(job.rollouts)
        }
        slots: list[list[RolloutPhases | None]] = [[None] * job.rollouts for job in jobs]
        for fut in as_completed(futures):
            index, phases = fut.result()
            slots[futures[fut]][index] = phases
            if progress is not None:
                progress()
        return [[p for p in row if p is not None] for row in slots]


def closed_loop_success(
    act: Callable[[dict], np.ndarray],
    task: str,
    robot: str,
    *,
    rollouts: int,
    seed: int = 0,
    image_size: int | None = None,
    progress: Callable[[], None] | None = None,
    start: str = "canonical",
) -> Proportion:
    """Success over ``rollouts`` seeded episodes in ``xembody.envs`` (Wilson 95% interval)."""
    env = make_eval_env(task, robot, image_size, start=start)
    successes = 0
    try:
        for i in range(rollouts):
            successes += int(run_rollout(env, act, rollout_seed(seed, i)).outcome == "success")
            if progress is not None:
                progress()
    finally:
        env.close()
    return wilson_interval(successes, rollouts)


__all__ = [
    "EVAL_SEED_OFFSET",
    "RolloutJob",
    "RolloutPool",
    "RolloutTrace",
    "clip_action",
    "closed_loop_success",
    "episode_mse",
    "make_eval_env",
    "offline_mse",
    "policy_fn",
    "rollout_seed",
    "run_rollout",
    "squared_errors",
    "trace_rollout",
]
