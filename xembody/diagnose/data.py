"""Behaviour-cloning data through the consumer path: ``tfds.load('xdemo/...')``.

A policy sees ``observation/state`` (8) and ``observation/object_state`` (K) — and, for image
policies, ``observation/image`` (+ ``wrist_image``) — and predicts the stored scaled ``action``
(optionally a chunk of the next ``k`` actions, the last action repeated past the episode's end).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xembody.diagnose.models import policy_features
from xembody.errors import DatasetError


@dataclass(frozen=True)
class Transitions:
    """Flat training/evaluation arrays for one dataset selection."""

    obs: np.ndarray  # (N, D) float32: policy_features(state, object_state)
    actions: np.ndarray  # (N, 7 * chunk) float32, scaled common actions
    embodiment: np.ndarray  # (N,) str
    episode: np.ndarray  # (N,) int, running episode index within this selection
    images: np.ndarray | None = None  # (N, C, 3, H, W) uint8
    #: (N, 7) bool, the episode's ``episode_metadata/action_mask`` (false: dimension not
    #: commanded by that embodiment, e.g. fetch's rotation; left out of the loss). None: all true.
    mask: np.ndarray | None = None

    @property
    def num_episodes(self) -> int:
        return int(self.episode.max()) + 1 if len(self.episode) else 0

    def __len__(self) -> int:
        return len(self.obs)

    def select(self, embodiment: str) -> Transitions:
        keep = self.embodiment == embodiment
        return Transitions(
            self.obs[keep],
            self.actions[keep],
            self.embodiment[keep],
            self.episode[keep],
            None if self.images is None else self.images[keep],
            None if self.mask is None else self.mask[keep],
        )


_STEP_BATCH = 512


def _concat_batches(batches: list[dict]) -> dict:
    """Concatenate a list of nested step batches along the first axis."""
    first = batches[0]
    if isinstance(first, dict):
        return {k: _concat_batches([b[k] for b in batches]) for k in first}
    return np.concatenate(batches) if len(batches) > 1 else first


def _chunk(actions: np.ndarray, k: int) -> np.ndarray:
    """``(T, 7) -> (T, 7k)``: row t holds actions t..t+k-1, the last one repeated at the end."""
    if k == 1:
        return actions
    T = len(actions)
    idx = np.minimum(np.arange(T)[:, None] + np.arange(k)[None, :], T - 1)
    return actions[idx].reshape(T, -1)


def load_transitions(
    name: str,
    split: str,
    *,
    data_dir: str | Path | None = None,
    embodiments: Iterable[str] | None = None,
    chunk: int = 1,
    image: bool = False,
    max_episodes: int | None = None,
    successful_only: bool = False,
) -> Transitions:
    """Read ``name`` (e.g. ``xdemo/panda`` or ``xdemo/all``) ``split`` with ``tfds.load``.

    ``successful_only`` keeps only episodes whose ``episode_metadata/success`` is true (the usual
    behaviour-cloning filter: a failed demonstration teaches the failure).
    """
    import tensorflow_datasets as tfds
    from absl import logging as absl_logging

    keep = None if embodiments is None else set(embodiments)
    level = absl_logging.get_verbosity()
    # TFDS warns once per load that FeatureConnector.dtype is deprecated (its own code): not ours
    absl_logging.set_verbosity(absl_logging.ERROR)
    try:
        skip = tfds.decode.SkipDecoding()
        decoders = (
            None if image else {"steps": {"observation": {"image": skip, "wrist_image": skip}}}
        )
        ds = tfds.load(
            name,
            split=split,
            data_dir=None if data_dir is None else str(data_dir),
            decoders=decoders,
            download=False,  # read what 'xembody build' wrote; never build or create anything here
        )
    except Exception as exc:  # TFDS raises many types; name the dataset and split
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DatasetError(
            f"{data_dir}: cannot load {name!r} split {split!r} ({first}); build it first with "
            "'xembody build'"
        ) from None
    finally:
        absl_logging.set_verbosity(level)
    obs, acts, embs, eps, imgs = [], [], [], [], []
    masks: list[np.ndarray] = []
    count = 0
    for episode in ds:
        emb = episode["episode_metadata"]["embodiment"].numpy().decode()
        if keep is not None and emb not in keep:
            continue
        if successful_only and not bool(episode["episode_metadata"]["success"].numpy()):
            continue
        # Whole batches of steps: arrays instead of a per-step Python loop.
        batches = list(tfds.as_numpy(episode["steps"].batch(_STEP_BATCH)))
        steps = _concat_batches(batches)
        o = policy_features(steps["observation"]["state"], steps["observation"]["object_state"])
        obs.append(o)
        acts.append(_chunk(steps["action"].astype(np.float32), chunk))
        embs.append(np.full(len(o), emb))
        eps.append(np.full(len(o), count))
        stored = episode["episode_metadata"].get("action_mask")
        dims = np.ones(7, dtype=bool) if stored is None else stored.numpy().astype(bool)
        masks.append(np.tile(dims, (len(o), 1)))
        if image:
            cams = [steps["observation"]["image"]]
            meta = episode["episode_metadata"]
            if "has_wrist_image" not in meta or bool(meta["has_wrist_image"].numpy()):
                cams.append(steps["observation"]["wrist_image"])
            imgs.append(np.stack(cams, axis=1).transpose(0, 1, 4, 2, 3))
        count += 1
        if max_episodes is not None and count >= max_episodes:
            break
    if not obs:
        raise DatasetError(
            f"{name!r} split {split!r} has no episodes"
            + (f" of {sorted(keep)}" if keep else "")
            + f" in {data_dir}"
        )
    return Transitions(
        np.concatenate(obs),
        np.concatenate(acts),
        np.concatenate(embs),
        np.concatenate(eps),
        np.concatenate(imgs) if image else None,
        np.concatenate(masks),
    )


__all__ = ["Transitions", "load_transitions"]
