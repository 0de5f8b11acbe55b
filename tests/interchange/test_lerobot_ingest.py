"""``xembody ingest --format lerobot`` on a LeRobot v3 dataset that xembody did not write
(SO-100 style: joints in ``observation.state`` named ``<joint>.pos``, 30 fps, a PNG camera and an
mp4 camera), written here with pyarrow and OpenCV by the published v3.0 layout."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from xembody.collect.recording import read_recording
from xembody.errors import RecordingError
from xembody.interchange import lerobot_format as lr
from xembody.interchange.ingest import ingest
from xembody.robots.config import RobotConfig

ROBOT = "z1arm"
FPS = 30
LENGTHS = (31, 25)
H, W = 12, 16


def make_dataset(root: Path, config: RobotConfig, names: list[str]) -> list[np.ndarray]:
    """Write the dataset; returns each episode's state rows ``(T, len(names))``."""
    import cv2

    features = {
        "observation.state": {"dtype": "float32", "shape": [len(names)], "names": names},
        "action": {"dtype": "float32", "shape": [len(names)], "names": names},
        "observation.images.front": {"dtype": "image", "shape": [H, W, 3],
                                     "names": ["height", "width", "channels"]},
        "observation.images.wrist": {"dtype": "video", "shape": [H, W, 3],
                                     "names": ["height", "width", "channels"]},
        **lr.DEFAULT_FEATURES,
    }  # fmt: skip
    lim = np.asarray(config.joint_limits)
    columns: dict[str, list[np.ndarray]] = {k: [] for k in features}
    states, episodes, images = [], [], []
    video = root / lr.VIDEO_PATH.format(
        video_key="observation.images.wrist", chunk_index=0, file_index=0
    )
    video.parent.mkdir(parents=True)
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), FPS, (W, H))
    start = 0
    for e, steps in enumerate(LENGTHS):
        t = np.arange(steps) / FPS
        by_name = {n: lim[:, 0].mean() + 0.0 * t for n in names}
        for j, joint in enumerate(config.joint_names):
            by_name[f"{joint}.pos"] = lim[j].mean() + 0.3 * np.sin(2 * np.pi * 0.5 * t + j + e)
        by_name["jointGripper.pos"] = np.where(t < 0.5, -1.2, 0.0)
        state = np.stack([by_name[n] for n in names], axis=1).astype(np.float32)
        states.append(state)
        columns["observation.state"].append(state)
        columns["action"].append(state + 0.01)
        for k in range(steps):
            frame = np.full((H, W, 3), (8 * k) % 250, dtype=np.uint8)
            images.append({"bytes": lr.encode_png(frame), "path": None})
            writer.write(frame)
        columns["timestamp"].append((np.arange(steps) / FPS).astype(np.float32))
        columns["frame_index"].append(np.arange(steps))
        columns["episode_index"].append(np.full(steps, e))
        columns["index"].append(np.arange(start, start + steps))
        columns["task_index"].append(np.full(steps, e))
        episodes.append({
            "episode_index": e, "tasks": [f"pour the water {e}"], "length": steps,
            "data/chunk_index": 0, "data/file_index": 0,
            "dataset_from_index": start, "dataset_to_index": start + steps,
            "videos/observation.images.wrist/chunk_index": 0,
            "videos/observation.images.wrist/file_index": 0,
            "videos/observation.images.wrist/from_timestamp": start / FPS,
            "videos/observation.images.wrist/to_timestamp": (start + steps) / FPS,
        })  # fmt: skip
        start += steps
    writer.release()
    frames = {k: np.concatenate(v) for k, v in columns.items() if v}
    frames["observation.images.front"] = images  # type: ignore[assignment]
    lr.write_frames(root / lr.DATA_PATH.format(chunk_index=0, file_index=0), features, frames)
    lr.write_tasks(root / lr.TASKS_PATH, ["pour the water 0", "pour the water 1"])
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = root / lr.EPISODES_PATH.format(chunk_index=0, file_index=0)
    path.parent.mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(episodes), path)
    info = {"codebase_version": "v3.0", "robot_type": "z1", "fps": FPS, "features": features,
            "data_path": lr.DATA_PATH, "video_path": lr.VIDEO_PATH}  # fmt: skip
    lr.write_json(root / lr.INFO_PATH, info)
    return states


def test_foreign_lerobot_dataset(tmp_path: Path, z1_registry: Path, z1: RobotConfig) -> None:
    names = ["jointGripper.pos", *[f"{j}.pos" for j in z1.joint_names[::-1]], "belt.pos"]
    states = make_dataset(tmp_path / "so100", z1, names)
    out = tmp_path / "raw"
    summary = ingest(ROBOT, "lerobot", tmp_path / "so100", out, task="pour", registry=z1_registry)
    assert summary.num_episodes == 2 and summary.resampled == 2
    episodes = list(read_recording(out / ROBOT / "pour" / "session_0.h5"))
    for e, (episode, state) in enumerate(zip(episodes, states, strict=True)):
        steps = LENGTHS[e]
        t_src = np.arange(steps) / FPS
        expected_steps = int(np.floor((steps - 1) / FPS * 20 + 1e-9)) + 1
        assert episode.num_steps == expected_steps
        for j, joint in enumerate(z1.joint_names):
            column = state[:, names.index(f"{joint}.pos")].astype(np.float64)
            expected = np.interp(episode.timestamps, t_src, column)
            np.testing.assert_allclose(episode.joint_positions[:, j], expected, atol=1e-6)
        held = np.searchsorted(t_src, episode.timestamps + 1e-9, side="right") - 1
        np.testing.assert_array_equal(episode.gripper_qpos[:, 0], state[held, 0])
        np.testing.assert_array_equal(episode.raw_action, state[held] + np.float32(0.01))
        assert episode.meta.instruction == f"pour the water {e}"
        assert sorted(episode.images) == ["front", "wrist"]
        front = episode.images["front"][:, 0, 0, 0].astype(int)
        np.testing.assert_array_equal(front, (8 * held) % 250)
        wrist = episode.images["wrist"].reshape(len(held), -1).mean(axis=1)
        np.testing.assert_allclose(wrist, (8 * held) % 250, atol=8)  # mpeg-4 is lossy


def test_foreign_lerobot_missing_joint(tmp_path: Path, z1_registry: Path, z1) -> None:
    names = ["jointGripper.pos", *[f"{j}.pos" for j in z1.joint_names[:-1]]]
    make_dataset(tmp_path / "so100", z1, names)
    with pytest.raises(
        RecordingError, match=r"episode 0, field 'joint_names': joints \['joint6'\]"
    ):
        ingest(ROBOT, "lerobot", tmp_path / "so100", tmp_path / "raw", task="pour",
               registry=z1_registry)  # fmt: skip
