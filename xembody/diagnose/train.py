"""Deterministic behaviour-cloning training loop (MSE on the scaled common action)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from xembody.diagnose.data import Transitions
from xembody.diagnose.models import PolicySpec, make_policy, random_crops

#: progress-bar updates per training run (the loss is read only at these steps)
PROGRESS_UPDATES = 100


@dataclass(frozen=True)
class TrainConfig:
    steps: int = 3000
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 1e-4
    seed: int = 0
    action_mask: tuple[bool, ...] = (True,) * 7
    #: torch intra-op threads; small policies train fastest (and reproducibly) on one.
    threads: int = 1
    #: Gaussian noise (in standardized units) added to the inputs of each batch: a cheap guard
    #: against the compounding errors of behaviour cloning in closed loop.
    obs_noise: float = 0.0
    #: torch device to train on ("cpu", "cuda", ...); the trained policy is returned on the CPU
    device: str = "cpu"


def train_bc(
    data: Transitions,
    spec: PolicySpec,
    config: TrainConfig,
    *,
    progress: str | None = None,
) -> torch.nn.Module:
    """Train a policy for exactly ``config.steps`` gradient steps; same seed -> same weights.

    ``data``'s arrays may be read-only (memory-mapped): the images are gathered batch by batch,
    never copied whole; an image policy with ``spec.crop`` trains on random crops of them
    (:func:`~xembody.diagnose.models.random_crops`). ``progress``: a bar with that label, updated
    :data:`PROGRESS_UPDATES` times (reading the loss only then).
    """
    from xembody._progress import progress_bar

    torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    model = make_policy(spec)
    device = torch.device(config.device)
    obs = torch.from_numpy(np.array(data.obs))
    target = torch.from_numpy(np.array(data.actions))
    images = data.images
    model.norm.fit(obs)  # type: ignore[operator,union-attr]
    mask = torch.tensor(config.action_mask * spec.chunk, dtype=torch.float32)  # (7 * chunk,)
    if data.mask is not None:  # per sample: the dataset's episode_metadata/action_mask
        per = np.tile(data.mask, (1, spec.chunk)).astype(np.float32)  # (N, 7 * chunk)
        sample_mask = torch.from_numpy(per) * mask
    else:
        sample_mask = mask.expand(len(obs), -1)
    if device.type != "cpu":
        model, obs, target = model.to(device), obs.to(device), target.to(device)
        sample_mask = sample_mask.to(device)
    optim = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(optim, T_max=config.steps)
    model.train()
    every = max(1, config.steps // PROGRESS_UPDATES)
    bar = progress_bar(
        config.steps, progress or "train", "step", enabled=progress is not None, leave=False
    )
    shown = 0
    for step in range(1, config.steps + 1):
        rows = rng.integers(0, len(obs), size=config.batch_size)
        idx = torch.from_numpy(rows).to(device)
        x = obs[idx]
        if config.obs_noise > 0:
            noise = torch.from_numpy(rng.standard_normal(x.shape).astype(np.float32)).to(device)
            x = x + noise * config.obs_noise * model.norm.std  # type: ignore[union-attr,operator]
        batch = None
        if images is not None:
            pixels = images[rows]
            if spec.crop:
                pixels = random_crops(pixels, spec.crop, rng)
            batch = torch.from_numpy(pixels).to(device)
        pred = model(x, batch)
        m = sample_mask[idx]
        loss = (((pred - target[idx]) ** 2) * m).sum() / m.sum().clamp(min=1.0)
        optim.zero_grad(set_to_none=True)
        loss.backward()
        optim.step()
        sched.step()
        if bar.enabled and (step % every == 0 or step == config.steps):
            bar.set_postfix(loss=f"{loss.item():.4f}", refresh=False)
            bar.update(step - shown)
            shown = step
    bar.close()
    model.learnt.copy_((sample_mask.sum(0) > 0).float())  # type: ignore[operator,union-attr]
    model.eval()
    return model.cpu()


__all__ = ["PROGRESS_UPDATES", "TrainConfig", "train_bc"]
