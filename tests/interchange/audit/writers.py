"""Write small foreign datasets in the three layouts ``xembody audit`` reads.

A dataset is a list of episodes, each a ``{field: (T, d) array}`` dict of its step fields,
named as the layout names them (``observation/state``, ``action``; LeRobot: ``observation.state``;
an action may be a dict ``action/<part>``). The writers are real:

- :func:`write_rlds`: a TFDS builder directory prepared by a ``GeneratorBasedBuilder`` (read back
  with ``tfds.builder_from_directory``), RLDS step features ``steps/...`` with
  ``is_first``/``is_last``/``is_terminal``, ``reward``, ``discount`` and a language instruction;
- :func:`write_lerobot`: a LeRobot v3 directory with xembody's LeRobot layout helpers
  (``meta/info.json``, ``meta/tasks.parquet``, ``meta/episodes``, ``data/chunk-000/file-000``);
- :func:`write_recordings`: the plain HDF5 layout, one group per episode.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

Episode = Mapping[str, np.ndarray]
LAYOUTS: tuple[str, ...] = ("rlds", "lerobot", "recordings")


def write(
    layout: str,
    path: Path,
    episodes: Sequence[Episode],
    *,
    fps: float | None = None,
    names: Mapping[str, Sequence[str]] | None = None,
    name: str = "foreign",
) -> Path:
    """Write ``episodes`` in ``layout`` under ``path``; returns the path to audit."""
    if layout == "rlds":
        return write_rlds(path, episodes, name=name)
    if layout == "lerobot":
        return write_lerobot(path, episodes, fps=fps or 20.0, names=names)
    return write_recordings(path, episodes, fps=fps)


def _tree(flat: Mapping[str, np.ndarray], leaf: Any) -> dict[str, Any]:
    """``{"observation/state": v}`` -> ``{"observation": {"state": leaf(v)}}``."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        node = out
        parts = key.split("/")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = leaf(np.asarray(value))
    return out


def _nest(flat: Mapping[str, np.ndarray], t: int) -> dict[str, Any]:
    """One step ``t`` of the episode's fields, nested (floats as float32)."""
    return _tree(flat, lambda v: v[t].astype(np.float32) if v.dtype.kind == "f" else v[t])


def _feature_tree(flat: Mapping[str, np.ndarray]) -> dict[str, Any]:
    import tensorflow_datasets as tfds

    return _tree(flat, lambda v: tfds.features.Tensor(shape=v.shape[1:], dtype=np.float32))


def _builder(name: str, features: Any, examples: list[dict[str, Any]]) -> Any:
    """A ``GeneratorBasedBuilder`` class named ``name`` (snake case) yielding ``examples``."""
    import tensorflow_datasets as tfds
    from etils import epath

    def _info(self: Any) -> Any:
        return tfds.core.DatasetInfo(builder=self, features=features)

    def _split_generators(self: Any, dl_manager: Any) -> Any:
        return {"train": self._generate_examples()}

    def _generate_examples(self: Any) -> Any:
        yield from enumerate(examples)

    def code_path(cls: Any) -> Any:  # TFDS's default probes importlib_resources
        return epath.Path(__file__)

    camel = "".join(part.capitalize() for part in name.split("_"))
    return type(
        camel,
        (tfds.core.GeneratorBasedBuilder,),
        {
            "VERSION": tfds.core.Version("1.0.0"),
            "_info": _info,
            "_split_generators": _split_generators,
            "_generate_examples": _generate_examples,
            "code_path": tfds.core.utils.classproperty(classmethod(code_path)),
            "__module__": __name__,
        },
        skip_registration=True,
    )


def write_rlds(path: Path, episodes: Sequence[Episode], *, name: str = "foreign") -> Path:
    """A TFDS builder directory ``path/<name>/1.0.0`` (module docstring); returns ``path``."""
    import tensorflow_datasets as tfds

    tfds.disable_progress_bar()
    step_features = _feature_tree(episodes[0])
    step_features.update(
        is_first=tfds.features.Tensor(shape=(), dtype=np.bool_),
        is_last=tfds.features.Tensor(shape=(), dtype=np.bool_),
        is_terminal=tfds.features.Tensor(shape=(), dtype=np.bool_),
        reward=tfds.features.Scalar(dtype=np.float32),
        discount=tfds.features.Scalar(dtype=np.float32),
        language_instruction=tfds.features.Text(),
    )
    features = tfds.features.FeaturesDict(
        {
            "steps": tfds.features.Dataset(step_features),
            "episode_metadata": {"file_path": tfds.features.Text()},
        }
    )
    examples = []
    for i, ep in enumerate(episodes):
        T = len(next(iter(ep.values())))
        steps = []
        for t in range(T):
            step = _nest(ep, t)
            step.update(
                is_first=t == 0, is_last=t == T - 1, is_terminal=t == T - 1, reward=0.0,
                discount=1.0, language_instruction="lift the cube",
            )  # fmt: skip
            steps.append(step)
        examples.append({"steps": steps, "episode_metadata": {"file_path": f"episode_{i}"}})
    _builder(name, features, examples)(data_dir=str(path)).download_and_prepare(
        download_config=tfds.download.DownloadConfig(verify_ssl=False)
    )
    return path


def write_lerobot(
    path: Path,
    episodes: Sequence[Episode],
    *,
    fps: float,
    names: Mapping[str, Sequence[str]] | None = None,
) -> Path:
    """A LeRobot v3 directory at ``path`` (module docstring); ``timestamp`` is written from the
    frame index and ``fps`` unless the episodes hold one."""
    import pyarrow as pa

    from xembody.interchange import lerobot_format as lr

    keys = list(episodes[0])
    features: dict[str, dict[str, Any]] = {}
    for key in keys:
        if key == "timestamp":
            continue
        width = int(np.asarray(episodes[0][key]).shape[1])
        column_names = list((names or {}).get(key, ())) or None
        features[key] = {"dtype": "float32", "shape": [width], "names": column_names}
    features.update(lr.DEFAULT_FEATURES)
    columns: dict[str, list[Any]] = {k: [] for k in features}
    rows = []
    index = 0
    for e, ep in enumerate(episodes):
        T = len(next(iter(ep.values())))
        for key in features:
            if key in ep:
                columns[key].append(np.asarray(ep[key], np.float32))
        if "timestamp" not in ep:
            columns["timestamp"].append(np.arange(T, dtype=np.float32) / np.float32(fps))
        columns["frame_index"].append(np.arange(T, dtype=np.int64))
        columns["episode_index"].append(np.full(T, e, dtype=np.int64))
        columns["index"].append(np.arange(index, index + T, dtype=np.int64))
        columns["task_index"].append(np.zeros(T, dtype=np.int64))
        rows.append({"episode_index": e, "tasks": ["lift the cube"], "length": T,
                     "data/chunk_index": 0, "data/file_index": 0,
                     "dataset_from_index": index, "dataset_to_index": index + T})  # fmt: skip
        index += T
    lr.write_frames(
        path / lr.DATA_PATH.format(chunk_index=0, file_index=0),
        features,
        {k: np.concatenate(v) for k, v in columns.items()},
    )
    lr.write_tasks(path / lr.TASKS_PATH, ["lift the cube"])
    lr.write_table(path / lr.EPISODES_PATH.format(chunk_index=0, file_index=0),
                   pa.Table.from_pylist(rows))  # fmt: skip
    lr.write_json(path / lr.INFO_PATH, {
        "codebase_version": lr.CODEBASE_VERSION, "robot_type": "foreign", "fps": fps,
        "total_episodes": len(episodes), "total_frames": index, "total_tasks": 1,
        "chunks_size": lr.CHUNKS_SIZE, "data_path": lr.DATA_PATH, "features": features,
    })  # fmt: skip
    return path


def write_recordings(path: Path, episodes: Sequence[Episode], *, fps: float | None = None) -> Path:
    """A plain-layout HDF5 file ``path/episodes.h5`` (one group per episode); returns it."""
    import h5py

    path.mkdir(parents=True, exist_ok=True)
    target = path / "episodes.h5"
    with h5py.File(target, "w") as f:
        if fps is not None:
            f.attrs["fps"] = fps
        for i, ep in enumerate(episodes):
            group = f.create_group(f"episode_{i}")
            for key, value in ep.items():
                group.create_dataset(key, data=np.asarray(value, np.float32))
    return target


__all__ = ["LAYOUTS", "write", "write_lerobot", "write_recordings", "write_rlds"]
