"""Offline (action MSE per dimension) and closed-loop (success rate) evaluation of a policy."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from xembody.diagnose.data import Transitions
from xembody.diagnose.models import ACTION_DIM, policy_features
from xembody.diagnose.stats import Proportion, wilson_interval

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
        imgs = None if data.images is None else torch.from_numpy(data.images[start : start + batch])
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


def policy_fn(model: torch.nn.Module, image: bool = False) -> Callable[[dict], np.ndarray]:
    """Wrap a model as ``obs dict -> scaled action (7,)``, clipped; a chunk model's predictions
    are temporally ensembled (the returned function has ``reset()`` for each new episode)."""
    chunk = int(getattr(getattr(model, "spec", None), "chunk", 1))
    ensemble = ChunkEnsemble(chunk) if chunk > 1 else None

    @torch.no_grad()
    def act(obs: dict) -> np.ndarray:
        x = policy_features(obs["state"][None], obs["object_state"][None])
        imgs = None
        if image:
            cams = [obs["image"]] + ([obs["wrist_image"]] if "wrist_image" in obs else [])
            imgs = torch.from_numpy(np.stack(cams)[None].transpose(0, 1, 4, 2, 3).copy())
        out = model(torch.from_numpy(x), imgs)[0].numpy().astype(np.float64)
        a = out[:ACTION_DIM] if ensemble is None else ensemble(out)
        return clip_action(a).astype(np.float32)

    act.reset = ensemble.reset if ensemble is not None else (lambda: None)  # type: ignore[attr-defined]
    return act


def closed_loop_success(
    act: Callable[[dict], np.ndarray],
    task: str,
    robot: str,
    *,
    rollouts: int,
    seed: int = 0,
    image_size: int | None = None,
    progress: Callable[[], None] | None = None,
) -> Proportion:
    """Success over ``rollouts`` seeded episodes in ``xembody.envs`` (Wilson 95% interval)."""
    from xembody import envs

    kwargs: dict = {"obs_mode": "lowdim"} if image_size is None else {"image_size": image_size}
    env = envs.make(task, robot, **kwargs)
    successes = 0
    try:
        for i in range(rollouts):
            obs, info = env.reset(seed=EVAL_SEED_OFFSET + seed * 10_000 + i)
            getattr(act, "reset", lambda: None)()
            done = False
            success = False
            while not done:
                obs, _, terminated, truncated, info = env.step(act(obs))
                success = success or bool(info.get("success", False))
                done = terminated or truncated
            successes += int(success)
            if progress is not None:
                progress()
    finally:
        env.close()
    return wilson_interval(successes, rollouts)


__all__ = [
    "EVAL_SEED_OFFSET",
    "clip_action",
    "closed_loop_success",
    "episode_mse",
    "offline_mse",
    "policy_fn",
    "squared_errors",
]
