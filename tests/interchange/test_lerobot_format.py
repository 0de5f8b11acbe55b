"""LeRobot v3 file helpers: rolling data files, the HF schema metadata, tasks, statistics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from xembody.interchange import lerobot_format as lr

FEATURES = {
    "observation.state": {"dtype": "float32", "shape": [3], "names": ["a", "b", "c"]},
    "observation.images.cam": {"dtype": "image", "shape": [4, 5, 3], "names": None},
    "observation.images.video": {"dtype": "video", "shape": [4, 5, 3], "names": None},
    **lr.DEFAULT_FEATURES,
}


def episode_columns(e: int, steps: int) -> dict[str, object]:
    frame = np.full((4, 5, 3), e, dtype=np.uint8)
    return {
        "observation.state": np.full((steps, 3), e, dtype=np.float32),
        "observation.images.cam": [{"bytes": lr.encode_png(frame), "path": None}] * steps,
        "timestamp": (np.arange(steps) / 10).astype(np.float32),
        "frame_index": np.arange(steps),
        "episode_index": np.full(steps, e),
        "index": np.arange(e * steps, (e + 1) * steps),
        "task_index": np.zeros(steps, dtype=np.int64),
    }


def test_frame_files_roll_over(tmp_path: Path) -> None:
    writer = lr.FrameFileWriter(tmp_path, FEATURES, max_mb=1e-4)  # ~100 bytes: one episode each
    places = [writer.write(episode_columns(e, 6)) for e in range(3)]
    writer.close()
    assert places == [(0, 0), (0, 1), (0, 2)]
    files = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*.parquet"))
    assert files == [f"data/chunk-000/file-00{i}.parquet" for i in range(3)]
    table = lr.read_parquet_dir(tmp_path, "data")
    assert table.num_rows == 18
    assert "observation.images.video" not in table.column_names  # videos live in videos/
    np.testing.assert_array_equal(lr.column_array(table, "episode_index"), np.repeat([0, 1, 2], 6))
    state = lr.column_array(table, "observation.state")
    assert state.shape == (18, 3) and state[-1, 0] == 2.0
    cell = table.column("observation.images.cam")[7].as_py()
    np.testing.assert_array_equal(lr.decode_image(cell["bytes"], "x"), np.ones((4, 5, 3)))
    hf = json.loads(
        pq.read_schema(tmp_path / "data/chunk-000/file-000.parquet").metadata[b"huggingface"]
    )
    assert hf["info"]["features"]["observation.images.cam"] == {"_type": "Image"}
    assert hf["info"]["features"]["observation.state"]["length"] == 3


def test_tasks_and_stats(tmp_path: Path) -> None:
    lr.write_tasks(tmp_path / lr.TASKS_PATH, ["pick up the red cube", "stack"])
    assert lr.read_tasks(tmp_path) == {0: "pick up the red cube", 1: "stack"}
    x = np.arange(101, dtype=np.float64)[:, None] * [1.0, -2.0]
    stats = lr.feature_stats(x)
    assert stats["min"] == [0.0, -200.0] and stats["max"] == [100.0, 0.0]
    assert stats["q50"] == [50.0, -100.0] and stats["q01"] == [1.0, -198.0]
    assert stats["count"] == [101]
    frames = np.zeros((2, 3, 3, 3), dtype=np.uint8)
    frames[..., 0] = 255
    image = lr.image_stats(frames, count=40)
    assert image["mean"] == [[[1.0]], [[0.0]], [[0.0]]] and image["count"] == [40]


def test_stats_leave_padding_out() -> None:
    x = np.array([[1.0, 5.0], [3.0, 0.0], [5.0, 0.0]])  # column 1: one real value, then padding
    valid = np.array([[True, True], [True, False], [True, False]])
    stats = lr.feature_stats(x, valid)
    assert stats["mean"] == [3.0, 5.0] and stats["std"][1] == 0.0
    assert stats["min"] == [1.0, 5.0] and stats["q50"] == [3.0, 5.0]
    assert stats["count"] == [3]
    assert list(stats) == list(lr.feature_stats(x))  # same fields, same order
    assert lr.feature_stats(x, np.zeros((3, 2), bool))["mean"] == [0.0, 0.0]  # no data: zeros
