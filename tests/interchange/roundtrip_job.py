"""The end-to-end interchange job, run in a fresh process by ``test_roundtrip.py``.

A fresh process because ``xdemo``'s builder configs come from the registry at import time and
this job needs the user registry (``$XEMBODY_REGISTRY``) that holds the Z1. Steps: plain HDF5
recordings of the Z1 (50 Hz) -> ``ingest`` -> ``build`` ``xdemo/z1arm`` and ``xdemo/all`` ->
``export lerobot`` both -> ``ingest --format lerobot`` both -> ``build`` again -> compare.
Writes ``result.json`` into the work directory given as the only argument.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import h5py
import numpy as np

ROBOT = "z1arm"
SESSIONS, EPISODES, SAMPLES, RATE, IMAGE = 3, 2, 41, 50.0, 16


def write_sources(folder: Path, config: Any) -> list[Path]:
    folder.mkdir(parents=True)
    lim = np.asarray(config.joint_limits)
    mid, half = lim.mean(axis=1), (lim[:, 1] - lim[:, 0]) / 4
    paths = []
    for s in range(SESSIONS):
        path = folder / f"session{s}.h5"
        with h5py.File(path, "w") as f:
            for k in range(EPISODES):
                rng = np.random.default_rng([s, k])
                t = np.arange(SAMPLES + 5 * k) / RATE
                q = mid + half * np.sin(2 * np.pi * rng.uniform(0.2, 0.5, config.dof) * t[:, None])
                g = f.create_group(f"episode_{k}")
                g["joint_positions"] = q
                g["joint_names"] = np.array(config.joint_names, dtype=h5py.string_dtype())
                g["timestamps"] = t
                g["gripper_qpos"] = np.where(t < t[-1] / 2, -1.5, -0.2)[:, None]
                g["actions"] = rng.normal(size=(t.size, 3 + s))  # raw lengths differ by session
                g["object_state"] = rng.normal(size=(t.size, 2 * k))
                g["reward"] = (np.arange(t.size) == t.size - 1) * float(k)
                size = (t.size, IMAGE, IMAGE, 3)
                g["images/agentview"] = rng.integers(0, 255, size, dtype=np.uint8)
                if s == 0:
                    g["images/robot0_eye_in_hand"] = rng.integers(0, 255, size, dtype=np.uint8)
        paths.append(path)
    return paths


def load(data_dir: Path, config: str) -> dict[str, dict[str, Any]]:
    """``{episode_id: arrays}`` of every split except the subsets (mini, test_<robot>)."""
    import tensorflow_datasets as tfds

    builder = tfds.builder(f"xdemo/{config}", data_dir=str(data_dir))
    out: dict[str, dict[str, Any]] = {}
    for split in ("train", "val", "test"):
        if split not in builder.info.splits:
            continue
        for ep in tfds.as_numpy(tfds.load(f"xdemo/{config}", data_dir=str(data_dir), split=split)):
            steps = list(ep["steps"])
            key = ep["episode_metadata"]["episode_id"].decode()
            out[key] = {
                "split": split,
                "state": np.stack([s["observation"]["state"] for s in steps]),
                "action": np.stack([s["action"] for s in steps]),
                "joint_state": np.stack([s["observation"]["joint_state"] for s in steps]),
                "raw_action": np.stack([s["raw_action"] for s in steps]),
                "image": np.stack([s["observation"]["image"] for s in steps]),
                "wrist": bool(ep["episode_metadata"]["has_wrist_image"]),
            }
    return out


def compare(a: dict[str, dict[str, Any]], b: dict[str, dict[str, Any]], dof: int) -> dict[str, Any]:
    diffs = {"state": 0.0, "action": 0.0, "joint_state": 0.0, "raw_action": 0.0}
    lengths_equal = sorted(a) == sorted(b)
    images_equal = True
    splits_equal = True
    for key in sorted(set(a) & set(b)):
        x, y = a[key], b[key]
        lengths_equal &= len(x["action"]) == len(y["action"])
        if len(x["action"]) != len(y["action"]):
            continue
        for name in diffs:
            u, v = x[name], y[name]
            if name == "joint_state":
                u, v = u[:, :dof], v[:, :dof]
            diffs[name] = max(diffs[name], float(np.max(np.abs(u - v))))
        images_equal &= bool(np.array_equal(x["image"], y["image"])) and x["wrist"] == y["wrist"]
        splits_equal &= x["split"] == y["split"]
    return {
        "episodes": [len(a), len(b)],
        "lengths_equal": lengths_equal,
        "max_abs": diffs,
        "images_equal": images_equal,
        "splits_equal": splits_equal,
        "splits": sorted({x["split"] for x in a.values()}),
        "lengths": sorted(len(x["action"]) for x in a.values()),
    }


def main(work: Path) -> None:
    import tensorflow_datasets as tfds

    from xembody.cli import main as main_cli
    from xembody.interchange import export_lerobot
    from xembody.interchange.ingest import ingest
    from xembody.rlds.build import build
    from xembody.robots.registry import load_registry

    tfds.disable_progress_bar()
    config = load_registry()[ROBOT]
    raw, raw_lr, raw_all = work / "raw", work / "raw_lerobot", work / "raw_lerobot_all"
    for s, path in enumerate(write_sources(work / "sources", config)):
        ingest(ROBOT, "hdf5", path, raw, task="pour", session=s)
    first, second = work / "tfds1", work / "tfds2"
    build(raw, data_dir=first, configs=[ROBOT, "all"], image_size=IMAGE)
    cli = ["export", "lerobot", f"xdemo/{ROBOT}", "--out", str(work / f"lerobot_{ROBOT}")]
    cli += ["--split", "all"]
    exports: dict[str, Any] = {ROBOT: {"cli_status": main_cli([*cli, "--data-dir", str(first)])}}
    summary = export_lerobot("xdemo/all", work / "lerobot_all", data_dir=first, split="all")
    export_format_2(first, work / f"lerobot_{ROBOT}_format2")
    exports["all"] = {"episodes": summary.num_episodes, "frames": summary.num_frames}
    ingest(ROBOT, "lerobot", work / f"lerobot_{ROBOT}", raw_lr)
    ingest(ROBOT, "lerobot", work / "lerobot_all", raw_all)
    build(raw_lr, data_dir=second, configs=[ROBOT], image_size=IMAGE)
    original = load(first, ROBOT)
    result = {
        "exports": exports,
        "per_robot": compare(original, load(second, ROBOT), config.dof),
        "pooled_vs_robot": compare(original, load(first, "all"), config.dof),
        "native": native_diffs(raw, raw_lr) | {"pooled": native_diffs(raw, raw_all)},
    }
    (work / "result.json").write_text(json.dumps(result, indent=2))


def export_format_2(data_dir: Path, out: Path) -> None:
    """The export of a build older than xdemo 3.0.0 (no ``episode_metadata/final_state``): its
    frames ``0 .. T-2`` and the terminal sidecar (export format 2), from this build with the
    final pose left out of what the exporter reads."""
    from xembody.interchange import lerobot_export

    real = lerobot_export._episodes

    def without_final(*args: Any, **kwargs: Any) -> Any:
        for ep in real(*args, **kwargs):
            for key in ("final_state", "final_joint_state", "final_object_state"):
                ep.get("episode_metadata", {}).pop(key, None)
            yield ep

    lerobot_export._episodes = without_final
    try:
        lerobot_export.export_lerobot(f"xdemo/{ROBOT}", out, data_dir=data_dir, split="all")
    finally:
        lerobot_export._episodes = real


def native_diffs(a: Path, b: Path) -> dict[str, Any]:
    """Largest differences between two raw directories, episode by episode: ``a``'s episodes as
    a build stores them (:func:`~xembody.collect.recording.executed_episode`) against ``b``'s,
    the final pose included."""
    from xembody.collect.recording import executed_episode, list_recordings, read_recording

    out = {"files": [], "joint_positions": 0.0, "gripper_qpos": 0.0, "raw_action": 0.0,
           "object_state": 0.0, "reward": 0.0, "final_joint_positions": 0.0,
           "final_gripper_qpos": 0.0, "flags_equal": True, "cameras": []}  # fmt: skip
    for pa, pb in zip(list_recordings(a), list_recordings(b), strict=True):
        out["files"].append([pa.relative_to(a).as_posix(), pb.relative_to(b).as_posix()])
        for x, y in zip(read_recording(pa), read_recording(pb), strict=True):
            x = executed_episode(x)
            for name in ("joint_positions", "gripper_qpos", "raw_action", "object_state", "reward",
                         "final_joint_positions", "final_gripper_qpos"):  # fmt: skip
                u, v = getattr(x, name), getattr(y, name)
                if u.shape != v.shape:
                    out[name] = float("inf")
                elif u.size:
                    out[name] = max(out[name], float(np.max(np.abs(u - v))))
            out["flags_equal"] &= (x.meta.success, x.meta.terminated, x.meta.instruction) == (
                y.meta.success, y.meta.terminated, y.meta.instruction
            )  # fmt: skip
            out["cameras"].append([sorted(x.images), sorted(y.images)])
    return out


if __name__ == "__main__":
    main(Path(sys.argv[1]))
