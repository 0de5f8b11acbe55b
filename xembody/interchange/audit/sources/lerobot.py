"""A LeRobot v3 dataset directory (``meta/info.json``, ``data/chunk-*/file-*.parquet``).

Every numeric feature of ``info.json`` (not ``image``/``video``, not LeRobot's bookkeeping
columns) is a field, named as LeRobot names it (``observation.state``, ``action``); its
``names`` name the columns. Only those columns are read from the parquet files (pyarrow), and
frames are grouped by ``episode_index`` in ``frame_index`` order. ``timestamp`` is kept; the rate
is ``info.json``'s ``fps``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from xembody.errors import DatasetError
from xembody.interchange import lerobot_format as lr
from xembody.interchange.audit.sources import Episodes, RawSource, numeric

#: LeRobot's bookkeeping columns (not conventions of the data).
BOOKKEEPING = ("episode_index", "frame_index", "index", "task_index")


def _names(spec: dict[str, Any]) -> tuple[str, ...]:
    names = spec.get("names")
    if isinstance(names, dict):
        names = next(iter(names.values()), None) if len(names) == 1 else None
    if isinstance(names, list) and all(isinstance(n, str) for n in names):
        return tuple(names)
    return ()


def open_lerobot(root: Path) -> RawSource:
    """The :class:`RawSource` of a LeRobot v3 directory."""
    info = lr.read_info(root)
    features: dict[str, Any] = info["features"]
    fields: dict[str, tuple[int, ...]] = {}
    names: dict[str, tuple[str, ...]] = {}
    for key, spec in features.items():
        if key in BOOKKEEPING or not isinstance(spec, dict):
            continue
        if spec.get("dtype") in ("image", "video", "string") or len(spec.get("shape", ())) > 1:
            continue
        fields[key] = tuple(int(s) for s in spec.get("shape", (1,)))
        if _names(spec):
            names[key] = _names(spec)
    paths = sorted((root / "data").glob("chunk-*/file-*.parquet"))
    if not paths:
        raise DatasetError(f"{root}: no parquet files under data/chunk-*/file-*.parquet")

    def read() -> Episodes:
        import pyarrow as pa
        import pyarrow.parquet as pq

        wanted = [*fields, "episode_index", "frame_index"]
        tables = []
        for path in paths:
            try:
                schema = pq.read_schema(path)
                tables.append(pq.read_table(path, columns=[c for c in wanted if c in schema.names]))
            except (OSError, pa.ArrowInvalid) as exc:
                raise DatasetError(f"{path}: cannot read parquet ({exc})") from None
        table = pa.concat_tables(tables, promote_options="default")
        for column in ("episode_index", "frame_index"):
            if column not in table.column_names:
                raise DatasetError(f"{root}/data, field {column!r}: missing")
        episode = lr.column_array(table, "episode_index").astype(np.int64)
        frame = lr.column_array(table, "frame_index").astype(np.int64)
        order = np.lexsort((frame, episode))
        ids = episode[order]
        columns = {k: lr.column_array(table, k) for k in fields if k in table.column_names}
        bounds = np.flatnonzero(np.diff(ids)) + 1
        for rows in np.split(order, bounds):
            index = int(episode[rows[0]])
            where = f"{root}, episode {index}"
            arrays = {}
            for key, values in columns.items():
                value = numeric(where, key, values[rows])
                if value is not None:
                    arrays[key] = value
            yield where, arrays

    return RawSource(root, "lerobot", fields, read, names, float(info["fps"]),
                     info.get("total_episodes"))  # fmt: skip


__all__ = ["open_lerobot"]
