"""``xembody export minari``: a built ``xdemo/<config>`` as a local Minari dataset.

Minari (Farama's offline-RL dataset standard for Gymnasium) stores each episode as ``T + 1``
observations, ``T`` actions, rewards, terminations and truncations. An ``xdemo`` 3.0.0 episode of
``T`` steps is exactly that: its step observations and the pose its last action reached
(``episode_metadata/final_state``, ``final_joint_state``, ``final_object_state``), every action
the one executed. Observations are the xembody environments' ``lowdim`` observations,
``{"state": (8,), "joint_state": (dof,), "object_state": (K,)}`` float32, actions the stored
scaled 7-D action; ``terminations`` is ``is_terminal`` on the last step, ``truncations`` true on
the last step of an episode that ran out of time. Values are the build's float32 ones as
``tfds.load`` gives them.

A per-robot config of one task records the Gymnasium id (``xembody/<Task>-<Robot>-v0``, lowdim,
the episodes' start mode) as the dataset's environment, so ``dataset.recover_environment()``
builds it, with the dataset's observation and action spaces (taken from that environment). The
pooled ``xdemo/all`` mixes robots of different DoF: it is written with ``joint_state`` padded to
the widest robot and no environment (Minari then needs both spaces; ``recover_environment``
refuses).

The dataset id is ``xembody/xdemo-<config>-<split>-v<major>`` (``<major>`` of the xdemo version),
written under ``out`` (Minari's ``MINARI_DATASETS_PATH``): read it with
``MINARI_DATASETS_PATH=<out> minari.load_dataset(id)``. The embodiment card of the build is copied
beside the data (``<out>/<id>/embodiment.json``). Needs ``minari`` (the ``[minari]`` extra) and,
for a per-robot config, the simulator (``[sim]``: the environment is made once for its spaces).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from xembody.errors import DatasetError

SPLITS: tuple[str, ...] = ("train", "val", "test", "all")


@dataclasses.dataclass(frozen=True)
class MinariExportSummary:
    """What :func:`export_minari` wrote."""

    dataset_id: str
    root: Path
    config: str
    split: str
    num_episodes: int
    num_steps: int
    env_id: str | None
    seconds: float

    def lines(self) -> list[str]:
        env = self.env_id or "none (a pooled config: no one environment)"
        return [
            f"wrote Minari dataset {self.dataset_id} from xdemo/{self.config} split {self.split}",
            f"  {self.num_episodes} episodes, {self.num_steps} steps, environment: {env}",
            f"  under {self.root}: MINARI_DATASETS_PATH={self.root} minari.load_dataset("
            f"{self.dataset_id!r})",
            f"  in {self.seconds:.1f} s",
        ]


def dataset_id(config: str, split: str, version: str) -> str:
    """``xembody/xdemo-<config>-<split>-v<major>``."""
    return f"xembody/xdemo-{config}-{split}-v{int(version.split('.')[0])}"


@contextlib.contextmanager
def _datasets_path(root: Path) -> Iterator[None]:
    """``MINARI_DATASETS_PATH`` set to ``root`` for Minari's own path functions."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def _episodes(builder: Any, splits: list[str]) -> Iterator[dict[str, Any]]:
    """Every episode of ``splits`` (no images), steps batched into arrays, as ``tfds.load`` reads
    them."""
    import tensorflow_datasets as tfds

    observation = builder.info.features["steps"]["observation"]
    cameras = [c for c in ("image", "wrist_image") if c in observation]
    skip = tfds.decode.SkipDecoding()
    decoders = {"steps": {"observation": dict.fromkeys(cameras, skip)}} if cameras else None
    for split in splits:
        ds = builder.as_dataset(split=split, shuffle_files=False, decoders=decoders)
        ds = ds.map(lambda e: {**e, "steps": e["steps"].batch(1 << 30).get_single_element()})
        yield from tfds.as_numpy(ds)


def _buffer(ep: dict[str, Any], index: int, dof: int, objects: int) -> Any:
    """One Minari ``EpisodeBuffer`` of an xdemo episode (module docstring)."""
    from minari.data_collector import EpisodeBuffer

    steps, meta = ep["steps"], ep["episode_metadata"]
    obs = steps["observation"]
    if "final_state" not in meta:
        raise DatasetError(
            f"episode {meta['episode_id'].decode()}: no episode_metadata/final_state (a build "
            "older than xdemo 3.0.0 ends on a zero-motion placeholder); rebuild it"
        )
    own = int(meta["object_state_dim"])
    observations = {
        "state": np.concatenate([obs["state"], meta["final_state"][None]]),
        "joint_state": np.concatenate([obs["joint_state"], meta["final_joint_state"][None]])[
            :, :dof
        ],
        "object_state": np.concatenate(
            [obs["object_state"][:, :own], meta["final_object_state"][None, :own]]
        ),
    }
    if own < objects:  # the pooled config: objects padded to the widest episode
        pad = np.zeros((observations["state"].shape[0], objects - own), np.float32)
        observations["object_state"] = np.concatenate([observations["object_state"], pad], 1)
    T = int(steps["action"].shape[0])
    terminal = np.zeros(T, dtype=bool)
    truncated = np.zeros(T, dtype=bool)
    terminal[-1] = bool(steps["is_terminal"][-1])
    truncated[-1] = not terminal[-1]
    return EpisodeBuffer(
        id=index,
        observations={k: np.asarray(v, dtype=np.float32) for k, v in observations.items()},
        actions=np.asarray(steps["action"], dtype=np.float32),
        rewards=np.asarray(steps["reward"], dtype=np.float64),
        terminations=terminal,
        truncations=truncated,
        infos={"success": np.full(T + 1, bool(meta["success"]))},
    )


def _env_spec(robot: str, task: str, start: str) -> Any:
    """The lowdim ``xembody/<Task>-<Robot>-v0`` spec with the episodes' start mode."""
    import gymnasium

    from xembody.envs.registration import env_id, register_envs

    register_envs()
    spec = gymnasium.spec(env_id(task, robot))
    return dataclasses.replace(spec, kwargs={**spec.kwargs, "obs_mode": "lowdim", "start": start})


def export_minari(
    dataset: str,
    out: str | os.PathLike[str],
    *,
    data_dir: str | os.PathLike[str] | None = None,
    split: str = "train",
    overwrite: bool = False,
    progress: bool = False,
) -> MinariExportSummary:
    """Write the ``split`` episodes of ``xdemo/<config>`` as a Minari dataset under ``out``.

    The dataset is written under ``<out>/.tmp-<pid>`` and moved into place; an existing one is
    replaced only with ``overwrite``. ``progress``: show the reading of the episodes
    (:mod:`xembody._progress`).
    """
    if split not in SPLITS:
        raise DatasetError(f"--split: expected one of {', '.join(SPLITS)}, found {split!r}")
    try:
        import minari
    except ImportError:
        raise DatasetError(
            "export minari needs Minari: pip install 'xembody[minari]' (minari==0.5.1)"
        ) from None
    import tensorflow_datasets as tfds

    from xembody._progress import tracked
    from xembody.rlds.locate import locate

    start_time = time.perf_counter()
    location = locate(dataset, data_dir)
    config, source = location.config, location.path
    builder = tfds.builder_from_directory(str(source))
    wanted = ("train", "val", "test") if split == "all" else (split,)
    splits = [s for s in wanted if s in builder.info.splits]
    if not splits:
        raise DatasetError(f"{source}: no {split} split to export")
    total = sum(int(builder.info.splits[name].num_examples) for name in splits)
    episodes = list(
        tracked(_episodes(builder, splits), total, "export minari: reading", "ep", enabled=progress)
    )
    if not episodes:
        raise DatasetError(f"{source}: split {split} has no episodes")
    meta = [e["episode_metadata"] for e in episodes]
    robots = sorted({m["embodiment"].decode() for m in meta})
    tasks = sorted({m["task"].decode() for m in meta})
    starts = sorted({m["start"].decode() for m in meta})
    joint_dim = int(episodes[0]["steps"]["observation"]["joint_state"].shape[1])
    dof = max(int(m["dof"]) for m in meta)
    objects = max(int(m["object_state_dim"]) for m in meta)
    env_spec = None
    observation_space: Any = None
    action_space: Any = None
    if len(robots) == 1 and len(tasks) == 1 and len(starts) == 1:
        import gymnasium

        env_spec = _env_spec(robots[0], tasks[0], starts[0])
        env = gymnasium.make(env_spec)
        try:
            observation_space, action_space = env.observation_space, env.action_space
        finally:
            env.close()
        for key, width in (("joint_state", dof), ("object_state", objects)):
            space = observation_space[key].shape
            if space != (width,):
                raise DatasetError(
                    f"{source}: observation/{key} has {width} columns, {env_spec.id} observes "
                    f"{space[0]}: the recordings are not of that environment"
                )
    else:
        observation_space, action_space = _pooled_spaces(joint_dim, objects)
        dof = joint_dim
    buffers = [_buffer(e, i, dof, objects) for i, e in enumerate(episodes)]
    name = dataset_id(config, split, source.name)
    root = Path(out)
    target = root / name
    if target.exists() and not overwrite:
        raise DatasetError(f"--out: {target} already exists (pass --overwrite to replace it)")
    from xembody._atomic import replace_directory, scratch_directory

    with scratch_directory(root / f".tmp-{os.getpid()}") as staging:
        with _datasets_path(staging):
            minari.create_dataset_from_buffers(
                dataset_id=name,
                buffer=buffers,
                env=env_spec,
                observation_space=observation_space,
                action_space=action_space,
                algorithm_name="xembody scripted expert (xdemo)",
                description=f"xdemo/{config} {split} split (xdemo {source.name}), every action "
                "the executed motion; conventions in embodiment.json",
                data_format="hdf5",
            )
        from xembody.normalize.card import CARD_FILE

        card = source / CARD_FILE
        if card.exists():
            shutil.copy2(card, staging / name / "embodiment.json")
        target.parent.mkdir(parents=True, exist_ok=True)
        replace_directory(staging / name, target)
    return MinariExportSummary(
        dataset_id=name,
        root=root,
        config=config,
        split=split,
        num_episodes=len(buffers),
        num_steps=sum(int(b.actions.shape[0]) for b in buffers),
        env_id=None if env_spec is None else env_spec.id,
        seconds=time.perf_counter() - start_time,
    )


def _pooled_spaces(joint_dim: int, objects: int) -> tuple[Any, Any]:
    """Observation and action spaces of a pooled config (no one environment to take them from)."""
    import gymnasium

    from xembody.envs.base import ACTION_HIGH, ACTION_LOW

    box = gymnasium.spaces.Box
    observation = gymnasium.spaces.Dict(
        {
            "state": box(-np.inf, np.inf, (8,), np.float32),
            "joint_state": box(-np.inf, np.inf, (joint_dim,), np.float32),
            "object_state": box(-np.inf, np.inf, (objects,), np.float32),
        }
    )
    return observation, box(ACTION_LOW, ACTION_HIGH, dtype=np.float32)


__all__ = ["SPLITS", "MinariExportSummary", "dataset_id", "export_minari"]
