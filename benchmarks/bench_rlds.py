"""``xdemo`` build and read throughput against raw TFRecord I/O of the same examples.

Data: synthetic Panda recordings (:mod:`xembody.rlds.synthetic`), 4 sessions x 5 episodes x 100
steps, two 64x64 cameras.

- build (after a one-episode warm-up build, so imports and URDF loading are not timed):
  ``xembody.rlds.build.build`` of ``xdemo/panda`` (reading HDF5, URDF FK, checks, splits,
  statistics, PNG encoding, TFDS writing and shuffling, side files, atomic swap) vs writing the
  very same serialized examples (read back from the built files) with a raw
  ``tf.io.TFRecordWriter``: the I/O floor. Steps per second and MB (of TFRecord bytes) per second.
- read: ``tfds.load('xdemo/panda')`` iterating every step of every episode (all features decoded)
  vs a raw ``TFRecordDataset`` with ``tf.io.parse_single_example`` (VarLen specs) and PNG decoding
  of both cameras. Steps per second.
- PNG: the builder's encoder (:func:`xembody.rlds.convert.encode_png`, OpenCV, zlib level 1) vs
  TensorFlow's ``encode_png`` (what ``tfds.features.Image`` does with an array; level 6), frames
  per second on the recordings' 64x64 frames.
- Beam: ``build(..., beam=True)`` with the local DirectRunner, 2 multi-processing workers vs 1
  (in-memory) worker, steps per second (after a warm-up Beam build). On 2 shared cores the
  worker start-up (each imports TensorFlow, torch) dominates a build this small.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks._table import BenchRow

SESSIONS, EPISODES, STEPS, IMAGE = 4, 5, 100, 64
CONFIG = "panda"


def _tfrecord_files(version_dir: Path) -> list[str]:
    return sorted(str(p) for p in version_dir.glob("xdemo-*.tfrecord-*") if "-mini." not in p.name)


def _raw_read(files: list[str], builder: Any) -> int:
    """Steps read by a plain TFRecordDataset + parse + PNG decode of both cameras."""
    import tensorflow as tf

    info = builder.info.features.get_serialized_info()
    flat: dict[str, Any] = {}

    def walk(prefix: str, node: Any) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                walk(f"{prefix}/{k}" if prefix else k, v)
        else:
            dtype = tf.as_dtype(node.dtype)
            if dtype == tf.string:
                flat[prefix] = tf.io.VarLenFeature(tf.string)
            elif dtype.is_floating:
                flat[prefix] = tf.io.VarLenFeature(tf.float32)
            else:
                flat[prefix] = tf.io.VarLenFeature(tf.int64)

    walk("", info)
    image_keys = [f"steps/observation/{name}" for name in ("image", "wrist_image")]
    steps_key = next(k for k in flat if k.endswith("steps/action"))

    def parse(record: Any) -> Any:
        ex = tf.io.parse_single_example(record, flat)
        out = {"n": tf.shape(ex[steps_key].values)[0] // 7}
        for key in image_keys:
            pngs = tf.sparse.to_dense(ex[key], default_value="")
            out[key] = tf.map_fn(
                lambda b: tf.io.decode_png(b, channels=3),
                pngs,
                fn_output_signature=tf.TensorSpec((None, None, 3), tf.uint8),
            )
        return out

    total = 0
    for ex in tf.data.TFRecordDataset(files).map(parse):
        total += int(ex["n"])
    return total


def run() -> list[BenchRow]:
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    import tensorflow as tf
    import tensorflow_datasets as tfds

    import xembody.rlds.plan as plan_module
    from xembody.rlds.build import build
    from xembody.rlds.synthetic import write_synthetic_recordings
    from xembody.robots import get_robot

    tfds.disable_progress_bar()
    rows: list[BenchRow] = []
    with tempfile.TemporaryDirectory(prefix="bench_rlds_") as tmp:
        raw, data = Path(tmp) / "raw", Path(tmp) / "tfds"
        write_synthetic_recordings(
            raw,
            [get_robot(CONFIG)],
            sessions=SESSIONS,
            episodes=EPISODES,
            steps=STEPS,
            image_size=IMAGE,
        )
        # warm-up on a one-episode copy: torch, the URDF and TensorFlow load outside the timing
        warm = Path(tmp) / "warm"
        write_synthetic_recordings(warm, [get_robot(CONFIG)], sessions=1, episodes=1, steps=5)
        build(warm, data_dir=Path(tmp) / "warm_tfds", configs=[CONFIG], image_size=IMAGE)
        plan_module._CACHE.clear()  # the timed build runs forward kinematics itself
        start = time.perf_counter()
        summary = build(raw, data_dir=data, configs=[CONFIG], image_size=IMAGE)
        build_s = time.perf_counter() - start
        result = summary.results[0]
        version_dir = result.version_dir
        files = _tfrecord_files(version_dir)
        records = [r.numpy() for f in files for r in tf.data.TFRecordDataset(f)]
        record_bytes = sum(len(r) for r in records)
        steps = SESSIONS * EPISODES * STEPS
        start = time.perf_counter()
        with tf.io.TFRecordWriter(str(Path(tmp) / "raw.tfrecord")) as writer:
            for r in records:
                writer.write(r)
        raw_write_s = time.perf_counter() - start
        rows.append(BenchRow("xdemo build (warm)", steps / build_s, steps / raw_write_s,
                             "raw TFRecordWriter", "steps/s"))  # fmt: skip
        rows.append(
            BenchRow(
                "xdemo build (warm)",
                record_bytes / 1e6 / build_s,
                record_bytes / 1e6 / raw_write_s,
                "raw TFRecordWriter",
                "MB/s",
            )
        )

        builder = tfds.builder_from_directory(str(version_dir))
        splits = [s for s in builder.info.splits if s != "mini"]
        start = time.perf_counter()
        read_steps = 0
        for split in splits:
            for episode in tfds.load(f"xdemo/{CONFIG}", data_dir=str(data), split=split):
                for _ in episode["steps"]:
                    read_steps += 1
        tfds_read_s = time.perf_counter() - start
        start = time.perf_counter()
        raw_steps = _raw_read(files, builder)
        raw_read_s = time.perf_counter() - start
        if raw_steps != read_steps or read_steps != steps:
            raise RuntimeError(f"read {read_steps} steps via TFDS, {raw_steps} raw, wrote {steps}")
        rows.append(BenchRow("xdemo read (tfds.load, all steps)", read_steps / tfds_read_s,
                             raw_steps / raw_read_s, "TFRecordDataset+parse+PNG", "steps/s"))  # fmt: skip
        rows.append(_png_row(raw))
        rows.append(_beam_row(raw, warm, Path(tmp), steps))
    return rows


def _png_row(raw: Path) -> BenchRow:
    """Frames/s of the builder's PNG encoder vs TensorFlow's (the TFDS default)."""
    import tensorflow as tf

    from xembody.collect.recording import list_recordings, read_episode
    from xembody.rlds.convert import encode_png

    frames = read_episode(list_recordings(raw)[0], 0).images["agentview"]  # (T, H, W, 3)
    encode_png(frames[:2])
    tf.io.encode_png(frames[0])
    start = time.perf_counter()
    encode_png(frames)
    ours = time.perf_counter() - start
    start = time.perf_counter()
    for frame in frames:
        tf.io.encode_png(frame).numpy()
    theirs = time.perf_counter() - start
    return BenchRow(f"PNG encode {frames.shape[1]}x{frames.shape[2]}", len(frames) / ours,
                    len(frames) / theirs, "tf.io.encode_png (TFDS)", "frames/s")  # fmt: skip


def _beam_row(raw: Path, warm: Path, tmp: Path, steps: int) -> BenchRow:
    """Steps/s of the Beam build with 2 workers vs 1."""
    import xembody.rlds.plan as plan_module
    from xembody.rlds.build import build

    build(warm, data_dir=tmp / "warm_beam", configs=[CONFIG], image_size=IMAGE, beam=True)
    seconds = {}
    for workers in (1, 2):
        plan_module._CACHE.clear()
        start = time.perf_counter()
        build(raw, data_dir=tmp / f"beam{workers}", configs=[CONFIG], image_size=IMAGE,
              beam=True, workers=workers)  # fmt: skip
        seconds[workers] = time.perf_counter() - start
    return BenchRow("xdemo build --beam, 2 workers", steps / seconds[2], steps / seconds[1],
                    "--beam, 1 worker", "steps/s")  # fmt: skip


if __name__ == "__main__":
    from benchmarks._table import format_table

    print(format_table(run()))
