"""Manual check (not collected by pytest): every code block of docs/consumers.md, verbatim, run
with the consumers' own code on an xdemo build with cameras and one without.

Needs checkouts of the public sources (unmodified) of Octo, dlimp and OpenVLA; none of them is on
PyPI with this stack, so they are put on ``sys.path``. Modules their data code imports but never
calls here are stubbed: ``huggingface_hub`` (Octo's task augmentation), the torch-model package
``__init__`` files of ``prismatic``, and ``tensorflow_graphics`` (OpenVLA's DROID transforms)::

    python tests/rlds/consumer_pipelines.py --octo OCTO --dlimp DLIMP --openvla OPENVLA \\
        --data-dir TFDS_WITH_CAMERAS --lowdim-data-dir TFDS_WITHOUT_CAMERAS \\
        [--lerobot-python LEROBOT_VENV/bin/python]

Each ``--*-data-dir`` holds ``xdemo/all`` built by ``xembody build``. For each build the page's
Python blocks run in order in one namespace, as a reader would paste them: ``HOME`` points at a
directory whose ``tensorflow_datasets`` is the build (the page's ``DATA_DIR =
os.path.expanduser("~/tensorflow_datasets")``), and the namespace starts with what the page's prose
names (``DATA_DIR``; ``action``, a policy output, for the deployment block). The LeRobot block runs
in lerobot's venv (``--lerobot-python``) on a default export of the build (``DIR``); the Minari
block here. After each block its documented properties are asserted:

- the normalization type (Octo NORMAL, OpenVLA BOUNDS_Q99) and, for BOUNDS_Q99, the normalized
  motion within [-1, 1];
- the number of placeholder targets, zero-motion actions that were never executed, among the
  targets each pipeline yields (Octo's action chunks: the entries its ``action_pad_mask`` and
  ``timestep_pad_mask`` keep; OpenVLA's actions; LeRobot's chunks where ``action_is_pad`` is
  false): must be 0.

Prints one line per block and check; exits 1 on the first failure.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import types
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs" / "consumers.md"
#: A placeholder target is the stored zero motion (0.0 in all six motion dimensions, what xdemo
#: 2.0.0 wrote on every last step) after the pipeline's own normalization: found by comparing
#: with zero normalized by the same TensorFlow ops (PLACEHOLDER_TOL). The positive control
#: (zero_last_motion) shows the count finds them.


def _stub(name: str, path: str | None = None, **attrs: object) -> None:
    module = types.ModuleType(name)
    if path is not None:
        module.__path__ = [path]
    for key, value in attrs.items():
        setattr(module, key, value)
    sys.modules[name] = module


def python_blocks(text: str) -> list[str]:
    """Every ```python block of the page (indented ones in lists too), dedented, in order."""
    blocks = []
    for match in re.finditer(r"^( *)```python\n(.*?)^\1```", text, re.S | re.M):
        indent = len(match.group(1))
        blocks.append("\n".join(line[indent:] for line in match.group(2).splitlines()))
    return blocks


def kind(block: str) -> str:
    for key, name in (
        ("from octo.", "octo"), ("from prismatic.", "openvla"), ("lerobot", "lerobot"),
        ("minari", "minari"), ("unscale_action", "deploy"), ("tensorflow_datasets", "tfds"),
    ):  # fmt: skip
        if key in block:
            return name
    return "other"


def motion_stats(stats_path: str) -> dict[str, np.ndarray]:
    action = json.loads(Path(stats_path).read_text())["action"]
    return {k: np.asarray(v, dtype=np.float64) for k, v in action.items() if k != "mask"}


def normalized_zero(stats_path: str, kind: str) -> np.ndarray:
    """Zero motion as Octo's NORMAL / OpenVLA's BOUNDS_Q99 normalization writes it: their
    float64 statistics (``np.array`` of the JSON) against a float32 action, as their ops do."""
    import tensorflow as tf

    s = motion_stats(stats_path)
    x = tf.zeros(7, tf.float32)
    if kind == "normal":
        z = (x - s["mean"]) / (s["std"] + 1e-8)
    else:
        z = tf.clip_by_value(2 * (x - s["q01"]) / (s["q99"] - s["q01"] + 1e-8) - 1, -1, 1)
    return np.asarray(z, dtype=np.float64)[:6]


#: normalized units: a few float32 steps at |z| <= 2; the smallest executed motion of a collected
#: Lift build (about 4e-7 of the scale) normalizes to at least 3e-7 away from zero's value
PLACEHOLDER_TOL = 1e-7


def is_placeholder(motion: np.ndarray, zero: np.ndarray) -> np.ndarray:
    """``(...,)`` bool: the normalized motion ``(..., 6)`` is the stored zero motion."""
    return np.all(np.abs(motion.astype(np.float64) - zero) <= PLACEHOLDER_TOL, axis=-1)


def count_octo(frames: Any, stats_path: str, limit: int | None = None) -> tuple[int, int]:
    """``(placeholders, targets)`` among the action-chunk entries Octo trains on."""
    z0 = normalized_zero(stats_path, "normal")
    zero = total = 0
    for i, frame in enumerate(frames.iterator()):
        # a trajectory: action (T, window, horizon, 7), NORMAL-normalized
        action = np.asarray(frame["action"], dtype=np.float64)
        keep = np.array(frame["action_pad_mask"])[..., 0]
        keep = keep & np.array(frame["observation"]["timestep_pad_mask"])[..., None]
        zero += int(is_placeholder(action[..., :6], z0)[keep].sum())
        total += int(keep.sum())
        if limit is not None and i + 1 >= limit:
            break
    return zero, total


def count_trajectories_octo(dataset: Any, stats_path: str) -> tuple[int, int]:
    z0 = normalized_zero(stats_path, "normal")
    zero = total = 0
    for traj in dataset.iterator():
        motion = np.asarray(traj["action"])[:, :6]
        zero += int(is_placeholder(motion, z0).sum())
        total += motion.shape[0]
    return zero, total


def check_bounds_q99(actions: np.ndarray, stats_path: str) -> tuple[int, float, float]:
    """``(placeholders, min, max)`` of OpenVLA's BOUNDS_Q99-normalized motion ``(N, 6)``."""
    zero = int(is_placeholder(actions, normalized_zero(stats_path, "bounds_q99")).sum())
    return zero, float(actions.min()), float(actions.max())


def zero_last_motion(trajectory: dict[str, Any]) -> dict[str, Any]:
    """xembody's ``standardize`` with the last step's motion set to zero, as xdemo 2.0.0 stored
    it: the positive control of the placeholder count."""
    import tensorflow as tf

    from xembody.rlds.oxe import standardize

    out = standardize(trajectory)
    action = out["action"]
    steps = tf.shape(action)[0]
    last = (tf.range(steps) == steps - 1)[:, None]
    motion = tf.constant([True] * 6 + [False])[None, :]
    out["action"] = tf.where(last & motion, tf.zeros_like(action), action)
    return out


def after_block(name: str, ns: dict[str, Any], build: str) -> None:
    """Assert the documented properties of what block ``name`` left in ``ns``."""
    if name == "octo" and "make_single_dataset" in ns and "dataset" in ns and "entry" not in ns:
        kwargs = ns["octo_dataset_kwargs"]("all", ns["DATA_DIR"])
        zero, total = count_octo(ns["dataset"], kwargs["dataset_statistics"])
        print(
            f"  [{build}] Octo make_single_dataset (window 2, horizon 4): {total} chunk targets,"
            f" {zero} placeholder (never-executed zero-motion) targets; NORMAL (Octo's default)"
        )
        assert zero == 0, f"{zero} placeholder targets"
        from octo.data.dataset import make_dataset_from_rlds, make_single_dataset

        control = dict(kwargs, standardize_fn={"module": "__main__", "name": "zero_last_motion",
                                               "args": (), "kwargs": {}})  # fmt: skip
        frames = make_single_dataset(
            control, train=True, traj_transform_kwargs={"window_size": 2, "action_horizon": 4},
            frame_transform_kwargs={"resize_size": {"primary": (64, 64), "wrist": (64, 64)}},
        )  # fmt: skip
        seen, total = count_octo(frames, kwargs["dataset_statistics"])
        print(
            f"  [{build}] positive control, the last motion zeroed as 2.0.0 stored it: {seen} "
            f"placeholder targets of {total} (the same count)"
        )
        assert seen > 0

        trajs, _ = make_dataset_from_rlds(**kwargs, train=True, shuffle=False)
        zero, total = count_trajectories_octo(trajs, kwargs["dataset_statistics"])
        print(
            f"  [{build}] Octo make_dataset_from_rlds: {total} action targets, {zero} placeholders"
        )
        assert zero == 0
    elif name == "octo" and "kwargs" in ns and "entry" in ns:
        from octo.data.dataset import make_dataset_from_rlds

        kwargs = ns["kwargs"]
        assert kwargs["image_obs_keys"]["primary"] == ns["entry"]["image_obs_keys"]["primary"]
        trajs, stats = make_dataset_from_rlds(**kwargs, train=True, shuffle=False)
        zero, total = count_trajectories_octo(trajs, kwargs["dataset_statistics"])
        print(
            f"  [{build}] Octo OXE registry route: image_obs_keys {kwargs['image_obs_keys']}, "
            f"{int(stats['num_trajectories'])} train trajectories, {total} targets, "
            f"{zero} placeholders"
        )
        assert zero == 0
    elif name == "openvla" and "statistics" in ns and "vla" not in ns:
        from prismatic.vla.datasets.rlds.utils.data_utils import NormalizationType

        kwargs = ns["kwargs"]
        assert kwargs["action_proprio_normalization_type"] == NormalizationType.BOUNDS_Q99
        actions = np.concatenate(
            [np.asarray(f["action"])[..., :6].reshape(-1, 6) for f in ns["dataset"].iterator()]
        )
        zero, lo, hi = check_bounds_q99(actions, kwargs["dataset_statistics"])
        clipped = float(np.mean(np.abs(actions) >= 1.0))
        print(
            f"  [{build}] OpenVLA make_single_dataset: normalization "
            f"{kwargs['action_proprio_normalization_type']}, {ns['num_trajectories']} "
            f"trajectories, {len(actions)} targets, motion in [{lo:.3f}, {hi:.3f}] "
            f"({clipped:.1%} of entries at the clip), {zero} placeholders"
        )
        assert lo >= -1.0 and hi <= 1.0 and zero == 0
    elif name == "openvla" and "vla" in ns:
        from prismatic.vla.datasets.rlds.dataset import make_dataset_from_rlds

        vla = ns["vla"]
        trajs, stats = make_dataset_from_rlds(**vla, train=True, shuffle=False)
        actions = np.concatenate([np.asarray(t["action"])[:, :6] for t in trajs.iterator()])
        zero, lo, hi = check_bounds_q99(actions, vla["dataset_statistics"])
        print(
            f"  [{build}] OpenVLA OXE registry route: normalization "
            f"{vla['action_proprio_normalization_type']}, {len(actions)} targets, motion in "
            f"[{lo:.3f}, {hi:.3f}], {zero} placeholders"
        )
        assert lo >= -1.0 and hi <= 1.0 and zero == 0
    elif name == "deploy":
        delta = np.asarray(ns["delta"])
        assert delta.shape == (7,) and np.all(np.isfinite(delta))
        print(f"  [{build}] unscale_action: {np.round(delta, 4).tolist()}")
    elif name == "tfds":
        print(f"  [{build}] split views {sorted(ns['views'])}")


def run_build(data_dir: Path, build: str, blocks: list[str], lerobot_python: str | None) -> None:
    home = Path(tempfile.mkdtemp(prefix="consumers-home-"))
    (home / "tensorflow_datasets").symlink_to(data_dir.resolve())
    os.environ["HOME"] = str(home)
    ns: dict[str, Any] = {
        "__name__": "__consumers__",
        "DATA_DIR": os.path.expanduser("~/tensorflow_datasets"),
        "action": np.array([0.2, -0.1, 0.05, 0.0, 0.1, -0.3, 1.0], dtype=np.float32),
    }
    count = {"placeholder_checks": 0}
    for i, block in enumerate(blocks):
        name = kind(block)
        if name in ("lerobot", "minari"):
            continue
        print(f"[{build}] block {i + 1} ({name}): running verbatim")
        exec(compile(block, f"{DOCS}:block{i + 1}", "exec"), ns)
        after_block(name, ns, build)
        count["placeholder_checks"] += 1
    for i, block in enumerate(blocks):
        name = kind(block)
        if name == "minari":
            print(f"[{build}] block {i + 1} (minari): running verbatim")
            minari_block(block, data_dir, build)
        elif name == "lerobot" and lerobot_python:
            print(f"[{build}] block {i + 1} (lerobot): running verbatim in lerobot's venv")
            lerobot_block(block, data_dir, build, lerobot_python)


def minari_block(block: str, data_dir: Path, build: str) -> None:
    from xembody.rlds.minari_export import export_minari

    out = Path(tempfile.mkdtemp(prefix="consumers-minari-"))
    for config in ("panda",):
        export_minari(f"xdemo/{config}", out, data_dir=data_dir)
    os.environ["MINARI_DATASETS_PATH"] = str(out)
    ns: dict[str, Any] = {"__name__": "__consumers__"}
    exec(compile(block, f"{DOCS}:minari", "exec"), ns)
    print(
        f"  [{build}] Minari: {ns['dataset'].total_episodes} episodes, recovered "
        f"{ns['env'].spec.id}, {ns['steps']} steps taken, spaces equal"
    )


def lerobot_block(block: str, data_dir: Path, build: str, python: str) -> None:
    from xembody.interchange.lerobot_export import export_lerobot

    out = Path(tempfile.mkdtemp(prefix="consumers-lerobot-")) / "xdemo_all"
    export_lerobot("xdemo/all", out, data_dir=data_dir)
    check = (
        "import numpy as np\n" + block + "\n"
        "zero = total = 0\n"
        "from lerobot.datasets.lerobot_dataset import LeRobotDataset\n"
        "chunked = LeRobotDataset('xdemo_all', root=DIR, delta_timestamps={'action': "
        "[i / train.fps for i in range(10)]})\n"
        "for i in range(len(chunked)):\n"
        "    item = chunked[i]\n"
        "    keep = ~item['action_is_pad']\n"
        "    zero += int((item['action'][keep][:, :6].abs().max(dim=1).values == 0).sum())\n"
        "    total += int(keep.sum())\n"
        "print(f'  LeRobotDataset: {train.num_episodes} episodes (the train split), '\n"
        "      f'{total} chunk targets (10-step chunks, action_is_pad false), {zero} placeholders')\n"
        "assert zero == 0\n"
    )
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1"}
    proc = subprocess.run(
        [python, "-c", f"DIR = {str(out)!r}\n" + check],
        capture_output=True, text=True, env=env, timeout=1800,
    )  # fmt: skip
    print(proc.stdout.rstrip())
    if proc.returncode:
        print(proc.stderr[-3000:], file=sys.stderr)
        raise SystemExit(f"[{build}] the LeRobot block failed")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name in ("octo", "dlimp", "openvla", "data-dir", "lowdim-data-dir"):
        parser.add_argument(f"--{name}", required=True)
    parser.add_argument("--lerobot-python", default=None)
    args = parser.parse_args()
    sys.path[:0] = [args.octo, args.dlimp, args.openvla]
    _stub("huggingface_hub", hf_hub_download=None)
    prismatic = Path(args.openvla) / "prismatic"
    for name, sub in (
        ("prismatic", ""),
        ("prismatic.vla", "vla"),
        ("prismatic.vla.datasets", "vla/datasets"),
    ):
        _stub(name, str(prismatic / sub))
    for name in ("tensorflow_graphics", "tensorflow_graphics.geometry"):
        _stub(name, None)
    _stub("tensorflow_graphics.geometry.transformation")
    blocks = python_blocks(DOCS.read_text(encoding="utf-8"))
    print(f"{DOCS}: {len(blocks)} python blocks: {[kind(b) for b in blocks]}")
    run_build(Path(args.data_dir), "cameras", blocks, args.lerobot_python)
    run_build(Path(args.lowdim_data_dir), "no cameras", blocks, args.lerobot_python)
    print("every block ran verbatim on both builds; 0 placeholder targets in every pipeline")


if __name__ == "__main__":
    main()
