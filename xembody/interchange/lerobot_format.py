"""The LeRobotDataset v3.0 on-disk layout, as far as xembody writes and reads it.

Checked against the published layout (``lerobot/datasets/utils.py`` and
``dataset_metadata.py`` of huggingface/lerobot, ``CODEBASE_VERSION = "v3.0"``)::

    <root>/meta/info.json                                  codebase_version, fps, robot_type,
                                                           features {dtype, shape, names}, paths
    <root>/meta/stats.json                                 per feature: min, max, mean, std, count,
                                                           q01, q10, q50, q90, q99
    <root>/meta/tasks.parquet                              index ``task`` (text) -> ``task_index``
    <root>/meta/episodes/chunk-000/file-000.parquet        one row per episode: episode_index,
                                                           tasks, length, data/chunk_index,
                                                           data/file_index, dataset_from_index,
                                                           dataset_to_index, meta/episodes/...,
                                                           stats/<feature>/<stat>
    <root>/data/chunk-000/file-000.parquet                 one row per frame
    <root>/meta/xembody_terminal.parquet                   xembody exports only: each episode's
                                                           terminal step (see below)

Frame columns always include LeRobot's defaults ``timestamp`` (float32), ``frame_index``,
``episode_index``, ``index``, ``task_index`` (int64). Image features (``dtype: "image"``) are
stored inside the data parquet as the Hugging Face ``datasets.Image`` struct ``{bytes: PNG,
path}``, which is how LeRobot v3 keeps ``image`` features (``videos/`` holds only ``video``
features). The parquet files carry the ``huggingface`` schema metadata so ``datasets`` restores
the feature types. Only pyarrow and PIL are needed (no lerobot, no pandas).

**Final pose (format 3).** Every step of an ``xdemo`` 3.0.0 episode is a frame (each action was
executed from its frame's observation); the pose the last action reached is in the episodes
table (:data:`FINAL_STATE`, :data:`FINAL_JOINT_STATE`, :data:`FINAL_OBJECT_STATE`).

**Terminal steps (format 2).** An ``xdemo`` episode older than 3.0.0 ends on an observation whose
action is a zero-motion placeholder. A LeRobot frame's ``action`` is the action taken from that
frame's observation, so the export of such a build (``meta/xembody.json`` ``export_format`` 2)
writes frames ``0 .. T-2`` only and keeps step ``T-1`` in :data:`TERMINAL_PATH`: one row per episode, the frame columns of that step
(``frame_index`` = the episode's length in ``data/``, no ``index``) plus
:data:`LAST_FRAME_REWARD`. The last frame in ``data/`` carries the ending: ``next.done`` true,
``is_terminal`` of the terminal step, and ``next.reward`` = its own reward + the terminal step's
(the episode return is kept). :func:`restore_terminal_steps` undoes this for the readers.
Format 1 exports (before the sidecar; no ``export_format``) hold every step in ``data/``.
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from xembody._atomic import atomic_write_bytes, atomic_write_text
from xembody.errors import DatasetError

CODEBASE_VERSION = "v3.0"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
EPISODES_DIR = "meta/episodes"
XEMBODY_META_PATH = "meta/xembody.json"
#: The build's embodiment card (``embodiment.json``), carried by the export as it is.
EMBODIMENT_PATH = "meta/embodiment.json"
#: Each episode's terminal (observation-only) step of an xembody export (module docstring).
TERMINAL_PATH = "meta/xembody_terminal.parquet"
#: ``meta/xembody.json`` ``export_format``: 1 (every step a frame; implied when absent), 2 (the
#: terminal step in :data:`TERMINAL_PATH`), 3 (every step a frame, every action executed; the
#: pose the last action reached in the episodes table, :data:`FINAL_STATE` /
#: :data:`FINAL_JOINT_STATE`).
EXPORT_FORMAT = 3
#: Episodes-table columns of format 3: ``episode_metadata/final_state`` / ``final_joint_state``.
FINAL_STATE = "xembody/final_state"
FINAL_JOINT_STATE = "xembody/final_joint_state"
FINAL_OBJECT_STATE = "xembody/final_object_state"
#: Sidecar column: the last exported frame's own reward (``data/`` holds it plus the terminal's).
LAST_FRAME_REWARD = "xembody/last_frame_reward"
CHUNK_FILE_PATTERN = "chunk-{chunk_index:03d}/file-{file_index:03d}"
DATA_PATH = "data/" + CHUNK_FILE_PATTERN + ".parquet"
EPISODES_PATH = EPISODES_DIR + "/" + CHUNK_FILE_PATTERN + ".parquet"
VIDEO_PATH = "videos/{video_key}/" + CHUNK_FILE_PATTERN + ".mp4"
IMAGE_PATH = "images/{image_key}/episode-{episode_index:06d}/frame-{frame_index:06d}.png"
CHUNKS_SIZE = 1000
DATA_FILES_SIZE_IN_MB = 100
VIDEO_FILES_SIZE_IN_MB = 500
QUANTILES: tuple[float, ...] = (0.01, 0.10, 0.50, 0.90, 0.99)

DEFAULT_FEATURES: dict[str, dict[str, Any]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}


def encode_png(frame: np.ndarray) -> bytes:
    """PNG bytes of one ``(H, W, 3) uint8`` frame."""
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(np.asarray(frame, dtype=np.uint8)).save(buffer, format="PNG")
    return buffer.getvalue()


def decode_image(data: bytes, where: str) -> np.ndarray:
    """``(H, W, 3) uint8`` from encoded image bytes (PNG, JPEG, ...)."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(data)) as image:
            return np.asarray(image.convert("RGB"), dtype=np.uint8)
    except (UnidentifiedImageError, OSError) as exc:
        raise DatasetError(f"{where}: cannot decode image ({exc})") from None


def _hf_feature(spec: Mapping[str, Any]) -> dict[str, Any]:
    """The ``datasets`` feature dict (``Features.to_dict`` form) of one LeRobot feature."""
    dtype, shape = spec["dtype"], list(spec["shape"])
    if dtype == "image":
        return {"_type": "Image"}
    value = {"dtype": "string" if dtype == "string" else dtype, "_type": "Value"}
    if shape == [1]:
        return value
    if len(shape) == 1:
        return {"feature": value, "length": int(shape[0]), "_type": "Sequence"}
    return {"shape": shape, "dtype": dtype, "_type": f"Array{len(shape)}D"}


def hf_schema_metadata(features: Mapping[str, Mapping[str, Any]]) -> dict[bytes, bytes]:
    """The ``huggingface`` parquet schema metadata for ``features`` (``datasets`` reads it)."""
    body = {"info": {"features": {k: _hf_feature(v) for k, v in features.items()}}}
    return {b"huggingface": json.dumps(body).encode("utf-8")}


def arrow_column(spec: Mapping[str, Any], values: Any) -> Any:
    """A pyarrow array for one frame column: scalars, fixed-size lists, or image structs."""
    import pyarrow as pa

    dtype, shape = spec["dtype"], list(spec["shape"])
    if dtype in ("image", "video"):
        kind = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
        return pa.array(values, type=kind)
    arrow_type = {"float32": pa.float32(), "float64": pa.float64(), "int64": pa.int64(),
                  "bool": pa.bool_(), "string": pa.string()}[dtype]  # fmt: skip
    if shape == [1]:
        return pa.array(np.asarray(values).reshape(-1), type=arrow_type)
    array = np.ascontiguousarray(values).reshape(-1, int(np.prod(shape)))
    flat = pa.array(array.reshape(-1), type=arrow_type)
    return pa.FixedSizeListArray.from_arrays(flat, int(shape[0]))


def write_frames(
    path: Path, features: Mapping[str, Mapping[str, Any]], columns: Mapping[str, Any]
) -> None:
    """Write one data parquet file from per-feature column values (feature order kept).

    ``video`` features are not columns of the data files (they live in ``videos/``): skipped.
    """
    import pyarrow.parquet as pq

    table = frames_table(features, columns)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path, compression="snappy")


def frames_table(features: Mapping[str, Mapping[str, Any]], columns: Mapping[str, Any]) -> Any:
    """A pyarrow table of frame columns (``video`` features skipped), with the HF metadata."""
    import pyarrow as pa

    stored = {k: v for k, v in features.items() if v["dtype"] != "video"}  # videos: mp4 files
    arrays = [arrow_column(stored[name], columns[name]) for name in stored]
    table = pa.table(arrays, names=list(stored))
    return table.replace_schema_metadata(hf_schema_metadata(stored))


class FrameFileWriter:
    """Append episodes' frames to ``data/chunk-CCC/file-FFF.parquet`` files, LeRobot style.

    A file is closed and the next one started when it holds at least ``max_mb`` megabytes of
    frame data (PNG bytes plus numeric payload), so no file is much larger than that; after
    :data:`CHUNKS_SIZE` files the chunk index advances. :meth:`write` returns the
    ``(chunk_index, file_index)`` that received the episode (one episode never spans files).
    """

    def __init__(
        self, root: Path, features: Mapping[str, Mapping[str, Any]], max_mb: float
    ) -> None:
        self.root = root
        self.features = features
        self.max_bytes = float(max_mb) * 1024 * 1024
        self.chunk, self.file = 0, 0
        self._writer: Any = None
        self._bytes = 0.0

    def write(self, columns: Mapping[str, Any]) -> tuple[int, int]:
        import pyarrow.parquet as pq

        table = frames_table(self.features, columns)
        if self._writer is not None and self._bytes >= self.max_bytes:
            self._writer.close()
            self._writer, self._bytes = None, 0.0
            self.file += 1
            if self.file == CHUNKS_SIZE:
                self.chunk, self.file = self.chunk + 1, 0
        if self._writer is None:
            path = self.root / DATA_PATH.format(chunk_index=self.chunk, file_index=self.file)
            path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = pq.ParquetWriter(path, table.schema, compression="snappy")
        self._writer.write_table(table)
        self._bytes += table.nbytes
        return self.chunk, self.file

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None


def write_tasks(path: Path, tasks: Sequence[str]) -> None:
    """``meta/tasks.parquet``: pandas-style frame, index ``task``, column ``task_index``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode",
                            "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
             "numpy_type": "int64", "metadata": None},
            {"name": "task", "field_name": "task", "pandas_type": "unicode",
             "numpy_type": "object", "metadata": None},
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }  # fmt: skip
    table = pa.table(
        {
            "task_index": pa.array(range(len(tasks)), type=pa.int64()),
            "task": pa.array(list(tasks), type=pa.string()),
        }
    ).replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode("utf-8")})
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path)


def write_table(path: Path, table: Any) -> None:
    """Write one pyarrow table as a parquet file, atomically (:mod:`xembody._atomic`)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="snappy")
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, sink.getvalue().to_pybytes())


def write_json(path: Path, body: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(body, indent=4, ensure_ascii=False) + "\n")


def feature_stats(values: np.ndarray, valid: np.ndarray | None = None) -> dict[str, Any]:
    """LeRobot statistics of ``values  # (N, ...)`` over axis 0 (JSON-ready lists).

    ``valid  # (N, D)`` bool (``values`` as ``(N, D)``): only those entries count, per column
    (zero padding left out); a column without any valid entry gets zeros. ``count`` is ``N``.
    """
    x = np.asarray(values, dtype=np.float64)
    if valid is None:
        stats: dict[str, Any] = {
            "min": x.min(axis=0).tolist(),
            "max": x.max(axis=0).tolist(),
            "mean": x.mean(axis=0).tolist(),
            "std": x.std(axis=0).tolist(),
            "count": [int(x.shape[0])],
        }
        for q in QUANTILES:
            stats[f"q{round(q * 100):02d}"] = np.quantile(x, q, axis=0).tolist()
        return stats
    x = x.reshape(x.shape[0], -1)
    ok = np.asarray(valid, dtype=bool).reshape(x.shape)
    names = ["min", "max", "mean", "std", *(f"q{round(q * 100):02d}" for q in QUANTILES)]
    table = {name: np.zeros(x.shape[1]) for name in names}
    for d in range(x.shape[1]):
        column = x[ok[:, d], d]
        if column.size:
            table["min"][d], table["max"][d] = column.min(), column.max()
            table["mean"][d], table["std"][d] = column.mean(), column.std()
            for q in QUANTILES:
                table[f"q{round(q * 100):02d}"][d] = np.quantile(column, q)
    out: dict[str, Any] = {name: table[name].tolist() for name in names}
    out["count"] = [int(x.shape[0])]
    return {k: out[k] for k in ["min", "max", "mean", "std", "count", *names[4:]]}


def image_stats(frames: np.ndarray, count: int) -> dict[str, Any]:
    """Per-channel statistics ``(3, 1, 1)`` in [0, 1] of sampled frames ``(N, H, W, 3)``."""
    x = np.asarray(frames, dtype=np.float64).transpose(3, 0, 1, 2).reshape(3, -1) / 255.0
    shape = (3, 1, 1)
    stats: dict[str, Any] = {
        "min": x.min(axis=1).reshape(shape).tolist(),
        "max": x.max(axis=1).reshape(shape).tolist(),
        "mean": x.mean(axis=1).reshape(shape).tolist(),
        "std": x.std(axis=1).reshape(shape).tolist(),
        "count": [int(count)],
    }
    for q in QUANTILES:
        stats[f"q{round(q * 100):02d}"] = np.quantile(x, q, axis=1).reshape(shape).tolist()
    return stats


# ------------------------------------------------------------------------------------ reading
def read_info(root: Path) -> dict[str, Any]:
    """``meta/info.json`` of a LeRobot dataset, checked for a v3 codebase version."""
    path = root / INFO_PATH
    if not path.is_file():
        raise DatasetError(f"{root}: not a LeRobot dataset ({INFO_PATH} not found)")
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path}: invalid JSON ({exc})") from None
    if not isinstance(info, dict):
        raise DatasetError(f"{path}: expected a JSON object, found {type(info).__name__}")
    for key in ("codebase_version", "fps", "features"):
        if key not in info:
            raise DatasetError(f"{path}, field {key!r}: missing")
    version = str(info["codebase_version"])
    if not version.startswith("v3."):
        raise DatasetError(
            f"{path}, field 'codebase_version': expected a LeRobot v3 dataset ('v3.x'), found "
            f"{version!r} (convert it with lerobot's convert_dataset_v21_to_v30 first)"
        )
    if not isinstance(info["features"], dict):
        raise DatasetError(f"{path}, field 'features': expected an object")
    return info


def read_parquet_dir(root: Path, sub: str) -> Any:
    """All ``<root>/<sub>/chunk-*/file-*.parquet`` files as one pyarrow table (sorted order)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    paths = sorted((root / sub).glob("chunk-*/file-*.parquet"))
    if not paths:
        raise DatasetError(f"{root}: no parquet files under {sub}/chunk-*/file-*.parquet")
    tables = []
    for path in paths:
        try:
            tables.append(pq.read_table(path))
        except (OSError, pa.ArrowInvalid) as exc:
            raise DatasetError(f"{path}: cannot read parquet ({exc})") from None
    try:
        return pa.concat_tables(tables, promote_options="default")
    except pa.ArrowInvalid as exc:
        raise DatasetError(f"{root}/{sub}: parquet files do not share one schema ({exc})") from None


def read_tasks(root: Path) -> dict[int, str]:
    """``{task_index: task}`` from ``meta/tasks.parquet`` (empty if absent)."""
    import pyarrow.parquet as pq

    path = root / TASKS_PATH
    if not path.is_file():
        return {}
    table = pq.read_table(path)
    if "task" not in table.column_names or "task_index" not in table.column_names:
        raise DatasetError(
            f"{path}: expected columns 'task' and 'task_index', found {table.column_names}"
        )
    return {
        int(i): str(t)
        for i, t in zip(
            table.column("task_index").to_pylist(), table.column("task").to_pylist(), strict=True
        )
    }


def export_format(root: Path, meta: Mapping[str, Any]) -> int:
    """The ``export_format`` of an xembody export's ``meta/xembody.json`` (``meta``; 1 if absent).

    ``meta`` empty (no ``meta/xembody.json``: a dataset xembody did not write): 0.
    """
    if not meta:
        return 0
    value = meta.get("export_format", 1)
    if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= EXPORT_FORMAT:
        raise DatasetError(
            f"{root / XEMBODY_META_PATH}, field 'export_format': expected an integer 1.."
            f"{EXPORT_FORMAT}, found {value!r} (written by a newer xembody?)"
        )
    return value


def restore_terminal_steps(
    root: Path, data: Any, episodes: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]
) -> tuple[Any, bool]:
    """``(table, restored)``: the frames of ``data`` as the ``xdemo`` steps they came from.

    For an export of format 2 (``meta`` is its ``meta/xembody.json``) each episode's terminal
    step is appended from :data:`TERMINAL_PATH` and the last frame's ending is moved back onto it
    (``next.reward`` of the frame = :data:`LAST_FRAME_REWARD`, ``next.done`` and ``is_terminal``
    false; see the module docstring); the table then has no ``index`` column and every episode
    has ``length + 1`` rows (``restored`` true). Any other dataset: ``(data, False)`` unchanged.
    ``episodes`` are the ``meta/episodes`` rows (``episode_index``, ``length``).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    if export_format(root, meta) != 2:
        return data, False
    path = root / TERMINAL_PATH
    if not path.is_file():
        raise DatasetError(
            f"{root / XEMBODY_META_PATH}, field 'export_format': format {meta['export_format']} "
            f"keeps each episode's terminal step in {TERMINAL_PATH}, which is missing"
        )
    try:
        side = pq.read_table(path)
    except (OSError, pa.ArrowInvalid) as exc:
        raise DatasetError(f"{path}: cannot read parquet ({exc})") from None
    columns = [c for c in data.column_names if c != "index"]
    missing = [c for c in [*columns, LAST_FRAME_REWARD] if c not in side.column_names]
    if missing:
        raise DatasetError(f"{path}: columns {missing} missing (the data columns are {columns})")
    if any(e.get("length") is None for e in episodes):
        raise DatasetError(f"{root}/{EPISODES_DIR}, field 'length': missing (needed to place the "
                           f"terminal steps of {TERMINAL_PATH})")  # fmt: skip
    lengths = {int(e["episode_index"]): int(e["length"]) for e in episodes}
    side_ids = column_array(side, "episode_index").astype(np.int64)
    if sorted(side_ids.tolist()) != sorted(lengths):
        raise DatasetError(
            f"{path}, field 'episode_index': {side.num_rows} terminal steps for "
            f"{len(lengths)} episodes in {EPISODES_DIR} (expected one per episode)"
        )
    side_frames = column_array(side, "frame_index").astype(np.int64)
    wrong = [int(i) for i, f in zip(side_ids, side_frames, strict=True) if f != lengths[int(i)]]
    if wrong:
        raise DatasetError(
            f"{path}, field 'frame_index': episodes {wrong[:5]} have a terminal frame_index other "
            f"than their length in {EPISODES_DIR}"
        )
    ids = column_array(data, "episode_index").astype(np.int64)
    frame = column_array(data, "frame_index").astype(np.int64)
    last = frame == np.array([lengths.get(int(i), -1) for i in ids]) - 1
    reward_of = dict(zip(side_ids.tolist(), column_array(side, LAST_FRAME_REWARD), strict=True))
    table = data.select(columns)
    for name in ("next.reward", "next.done", "is_terminal"):
        if name not in columns:
            continue
        values = column_array(table, name).copy()
        if name == "next.reward":
            values[last] = [reward_of[int(i)] for i in ids[last]]
        else:
            values[last] = False
        position = table.schema.get_field_index(name)
        field = table.schema.field(position)
        table = table.set_column(position, field, pa.array(values, type=field.type))
    side = side.select(columns).cast(table.schema)
    return pa.concat_tables([table, side]), True


def column_array(table: Any, name: str, rows: np.ndarray | None = None) -> np.ndarray:
    """A numeric frame column as ``(N,)`` or ``(N, n)`` numpy (fixed- or variable-size lists)."""
    import pyarrow as pa

    column = table.column(name).combine_chunks()
    if rows is not None:
        column = column.take(pa.array(rows))
    if pa.types.is_fixed_size_list(column.type):
        size = column.type.list_size
        return column.flatten().to_numpy(zero_copy_only=False).reshape(len(column), size)
    if pa.types.is_list(column.type) or pa.types.is_large_list(column.type):
        return np.asarray(column.to_pylist(), dtype=np.float64)
    return column.to_numpy(zero_copy_only=False)


__all__ = [
    "CODEBASE_VERSION",
    "DATA_PATH",
    "DEFAULT_FEATURES",
    "EMBODIMENT_PATH",
    "EPISODES_PATH",
    "EXPORT_FORMAT",
    "FINAL_JOINT_STATE",
    "FINAL_OBJECT_STATE",
    "FINAL_STATE",
    "INFO_PATH",
    "LAST_FRAME_REWARD",
    "STATS_PATH",
    "TASKS_PATH",
    "TERMINAL_PATH",
    "XEMBODY_META_PATH",
    "FrameFileWriter",
    "arrow_column",
    "column_array",
    "decode_image",
    "encode_png",
    "export_format",
    "feature_stats",
    "frames_table",
    "hf_schema_metadata",
    "image_stats",
    "read_info",
    "read_parquet_dir",
    "read_tasks",
    "restore_terminal_steps",
    "write_frames",
    "write_json",
    "write_table",
    "write_tasks",
]
