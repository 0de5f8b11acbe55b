"""Behaviour-cloning data through the consumer path: ``tfds.load('xdemo/...')``.

A policy sees ``observation/state`` (8) and ``observation/object_state`` (K) — and, for image
policies, ``observation/image`` (+ ``wrist_image``) — and predicts the stored scaled ``action``
(optionally a chunk of the next ``k`` actions, the last action repeated past the episode's end),
on every step whose action was executed (:attr:`EpisodeArrays.acted`).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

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


#: the :class:`Transitions` fields :func:`save_transitions` writes, one ``.npy`` file each
_FIELDS = ("obs", "actions", "embodiment", "episode", "images", "mask")


def save_transitions(data: Transitions, directory: str | Path) -> Path:
    """Write ``data`` into ``directory`` (created), one ``<field>.npy`` per array that is set;
    :func:`open_transitions` reads it back. Temporary hand-over files between processes."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    for name in _FIELDS:
        array = getattr(data, name)
        if array is not None:
            np.save(out / f"{name}.npy", array, allow_pickle=False)
    return out


def open_transitions(directory: str | Path) -> Transitions:
    """The :class:`Transitions` :func:`save_transitions` wrote: images memory-mapped (read-only,
    read as they are indexed), the other arrays loaded."""
    root = Path(directory)
    arrays = {}
    for name in _FIELDS:
        path = root / f"{name}.npy"
        if path.exists():
            arrays[name] = np.load(path, mmap_mode="r" if name == "images" else None)
    return Transitions(**arrays)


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


@dataclass(frozen=True)
class EpisodeArrays:
    """One episode's raw consumer-path fields (what the alignment report and the policies read)."""

    embodiment: str
    episode_id: str  # episode_metadata/episode_id: <robot>/<task>/session_<k>/episode_<id>
    success: bool
    state: np.ndarray  # (T, 8) observation/state
    object_state: np.ndarray  # (T, 7 K) observation/object_state
    action: np.ndarray  # (T, 7) float32, scaled common action
    mask: np.ndarray  # (7,) bool, episode_metadata/action_mask
    images: np.ndarray | None = None  # (T, C, 3, H, W) uint8
    #: episode_metadata/start (canonical | native); None in datasets older than 2.0.0
    start: str | None = None
    #: the last step's action is the executed motion (xdemo >= 3.0.0, which stores
    #: episode_metadata/final_state); older builds store a zero-motion placeholder there
    last_executed: bool = True

    def __len__(self) -> int:
        return len(self.action)

    @property
    def acted(self) -> int:
        """Steps whose action is a training target: every executed one. That is every step of an
        xdemo >= 3.0.0 build, and all but the last of an older build, whose last action is a
        zero-motion placeholder (trained on, it teaches "stop" at the episode's final state)."""
        return len(self.action) if self.last_executed else max(len(self.action) - 1, 0)

    @property
    def targets(self) -> np.ndarray:
        """``(acted, 7)``: the actions a policy is fit to (the executed ones)."""
        return self.action[: self.acted]


_ORDER = re.compile(r"session_(\d+)/episode_(\d+)$")


def episode_order(episode_id: str) -> tuple[int, int, str]:
    """Sort key of ``<robot>/<task>/session_<k>/episode_<id>``: session, then episode, numerically
    (the same order in ``xdemo/<robot>`` and ``xdemo/all``, whatever order TFDS reads them in)."""
    m = _ORDER.search(episode_id)
    return (int(m.group(1)), int(m.group(2)), episode_id) if m else (-1, -1, episode_id)


def load_episodes(
    name: str,
    split: str,
    *,
    data_dir: str | Path | None = None,
    embodiments: Iterable[str] | None = None,
    image: bool = False,
    max_episodes: int | None = None,
    successful_only: bool = False,
) -> list[EpisodeArrays]:
    """Read ``name`` (e.g. ``xdemo/panda`` or ``xdemo/all``) ``split`` with ``tfds.load``, as
    episodes in episode order (:func:`episode_order`); ``max_episodes`` keeps the first ones.

    ``successful_only`` keeps only episodes whose ``episode_metadata/success`` is true (the usual
    behaviour-cloning filter: a failed demonstration teaches the failure).
    """
    from xembody.rlds.locate import locate

    location = locate(name, data_dir)  # DatasetNotFoundError before TensorFlow loads
    import tensorflow_datasets as tfds
    from absl import logging as absl_logging

    keep = None if embodiments is None else set(embodiments)
    level = absl_logging.get_verbosity()
    # TFDS warns once per load that FeatureConnector.dtype is deprecated (its own code): not ours
    absl_logging.set_verbosity(absl_logging.ERROR)
    try:
        observation = tfds.builder(
            location.tfds_name, data_dir=str(location.data_dir)
        ).info.features["steps"]["observation"]
        cameras = [k for k in ("image", "wrist_image") if k in observation]
        skip = tfds.decode.SkipDecoding()
        decoders = (
            None
            if image or not cameras
            else {"steps": {"observation": dict.fromkeys(cameras, skip)}}
        )
        ds = tfds.load(
            location.tfds_name,
            split=split,
            data_dir=str(location.data_dir),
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
    if image and "image" not in cameras:
        raise DatasetError(
            f"{data_dir}: {name!r} has no observation/image (built without cameras); record "
            "with cameras or use lowdim observations"
        )
    out: list[EpisodeArrays] = []
    for episode in ds:
        meta = episode["episode_metadata"]
        emb = meta["embodiment"].numpy().decode()
        if keep is not None and emb not in keep:
            continue
        success = bool(meta["success"].numpy())
        if successful_only and not success:
            continue
        # Whole batches of steps: arrays instead of a per-step Python loop.
        batches = list(tfds.as_numpy(episode["steps"].batch(_STEP_BATCH)))
        steps = _concat_batches(batches)
        stored = meta.get("action_mask")
        dims = np.ones(7, dtype=bool) if stored is None else stored.numpy().astype(bool)
        objects = np.asarray(steps["observation"]["object_state"])
        if "object_state_dim" in meta:  # zero-padded to a fixed width: keep the real columns
            objects = objects[:, : int(meta["object_state_dim"].numpy())]
        imgs = None
        if image:
            cams = [steps["observation"]["image"]]
            if "has_wrist_image" not in meta or bool(meta["has_wrist_image"].numpy()):
                cams.append(steps["observation"]["wrist_image"])
            imgs = np.stack(cams, axis=1).transpose(0, 1, 4, 2, 3)
        out.append(
            EpisodeArrays(
                embodiment=emb,
                episode_id=meta["episode_id"].numpy().decode(),
                success=success,
                state=np.asarray(steps["observation"]["state"]),
                object_state=objects,
                action=steps["action"].astype(np.float32),
                mask=dims,
                images=imgs,
                start=meta["start"].numpy().decode() if "start" in meta else None,
                last_executed="final_state" in meta,
            )
        )
    if not out:
        raise DatasetError(
            f"{name!r} split {split!r} has no episodes"
            + (f" of {sorted(keep)}" if keep else "")
            + f" in {data_dir}"
        )
    out.sort(key=lambda e: episode_order(e.episode_id))
    return out if max_episodes is None else out[:max_episodes]


def transitions_from_episodes(
    episodes: Sequence[EpisodeArrays],
    chunk: int = 1,
    history: int = 1,
    history_inputs: str = "all",
    objects: bool = True,
) -> Transitions:
    """Flatten ``episodes`` into :class:`Transitions` (episode index = position in the list);
    ``history`` frames of policy features per step (:func:`~xembody.diagnose.models.with_history`);
    ``objects=False``: features of the arm alone, no object poses (an image policy's)."""
    # torch: only when training data is made
    from xembody.diagnose.models import policy_features, with_history

    if not episodes:
        raise DatasetError("expected at least one episode, found none")
    # The executed steps (EpisodeArrays.acted): an xdemo < 3.0.0 placeholder is left out.
    rows = [(e, e.acted) for e in episodes]
    obs = [
        with_history(
            policy_features(e.state, e.object_state if objects else e.object_state[:, :0]),
            history,
            history_inputs,
        )[:n]
        for e, n in rows
    ]
    image = episodes[0].images is not None
    return Transitions(
        np.concatenate(obs),
        np.concatenate([_chunk(e.targets, chunk) for e, _ in rows]),
        np.concatenate([np.full(n, e.embodiment) for e, n in rows]),
        np.concatenate([np.full(n, i) for i, (_, n) in enumerate(rows)]),
        np.concatenate([e.images[:n] for e, n in rows]) if image else None,  # type: ignore[index]
        np.concatenate([np.tile(e.mask, (n, 1)) for e, n in rows]),
    )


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
    """:func:`load_episodes` flattened into :class:`Transitions` (see :func:`load_episodes`)."""
    episodes = load_episodes(
        name, split, data_dir=data_dir, embodiments=embodiments, image=image,
        max_episodes=max_episodes, successful_only=successful_only,
    )  # fmt: skip
    return transitions_from_episodes(episodes, chunk)


__all__ = [
    "EpisodeArrays",
    "Transitions",
    "episode_order",
    "load_episodes",
    "load_transitions",
    "open_transitions",
    "save_transitions",
    "transitions_from_episodes",
]
