"""``pip install xembody`` without extras, in a fresh venv: it registers a robot, computes states
and actions, ingests recordings and validates them, and has no simulator, TensorFlow or torch.

The venv is real (``python -m venv``, ``pip install`` of a copy of this source tree with
``constraints.txt``, the package registries reached as ``make install`` reaches them). What it
cannot do without extras (build, collect, diagnose, ``validate NAME``, LeRobot files) is listed in
docs/architecture.md. The core venv is built once per run (pytest-xdist workers share it); the
core + TensorFlow venv sees it through a ``.pth`` file and installs TensorFlow only.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
#: what ``[sim]``, ``[rlds]`` and ``[torch]`` bring; none may be installed in the core venv
EXTRAS_ONLY = ("mujoco", "robosuite", "gymnasium", "tensorflow", "tensorflow_datasets", "torch",
               "cv2", "pyarrow", "matplotlib")  # fmt: skip
Z1 = "package:example-robot-data/z1_description/urdf/z1.urdf"

#: Runs in the core venv: the robot registered by the CLI, its steps by the library, an NPZ
#: recording ingested and validated by the CLI. Prints one JSON line.
CORE_SCRIPT = """
import importlib.util, json, subprocess, sys
from pathlib import Path

import numpy as np

from xembody.normalize.steps import steps_from_joints
from xembody.robots import load_registry
from xembody.robots.config import resolve_urdf

work = Path(sys.argv[1])
cli = str(Path(sys.executable).with_name("xembody"))
registry = work / "registry.json"
run = lambda *a: subprocess.run([cli, *a], capture_output=True, text=True)
reg = run("robots", "register", "z1arm", "--urdf", str(resolve_urdf(sys.argv[2])),
          "--ee-link", "gripperStator", "--gripper-joints", "jointGripper",
          "--gripper-width", "0", "0.08", "--registry", str(registry))
assert reg.returncode == 0, reg.stderr
config = load_registry(registry)["z1arm"]
q = np.load(work / "q.npy")
grip = np.where(np.arange(len(q)) < len(q) // 2, -1.5, 0.0)
steps = steps_from_joints(config, q, grip[:, None], (grip < -0.5).astype(float))
np.savez(work / "ep.npz", joint_positions=q, joint_names=np.array(config.joint_names),
         fps=np.array(20.0), gripper_qpos=grip)
ing = run("ingest", "--robot", "z1arm", "--format", "npz", "--input", str(work / "ep.npz"),
          "--raw", str(work / "raw"), "--task", "wipe", "--registry", str(registry))
val = run("validate", "--raw", str(work / "raw"), "--registry", str(registry),
          "--json", str(work / "validate.json"))
print(json.dumps({
    "state": steps.state.tolist(), "action": steps.scaled.scaled.tolist(),
    "ingest": [ing.returncode, ing.stdout + ing.stderr],
    "validate": [val.returncode, val.stdout + val.stderr],
    "installed": [m for m in sys.argv[3].split(",") if importlib.util.find_spec(m)],
}))
"""


def make_venv(base: Path, *requirements: str, over: Path | None = None) -> Path:
    """A venv under ``base`` with xembody's core and ``requirements``.

    The core is a copy of this tree installed there, or, with ``over``, the core venv ``over``
    seen through a ``.pth`` file: pip counts its packages as installed and adds only what
    ``requirements`` bring beyond the core (``over`` itself is left as it was).
    """
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    if over is None:
        source = base / "source"
        shutil.copytree(ROOT / "xembody", source / "xembody",
                        ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
        for name in ("pyproject.toml", "README.md"):
            shutil.copy(ROOT / name, source / name)
        requirements = (str(source), *requirements)
    else:
        (site_packages(venv) / "xembody_core.pth").write_text(f"{site_packages(over)}\n")
        before = sorted(p.name for p in site_packages(over).iterdir())
    # --no-compile: modules compile when first imported, as they would without a .pyc
    pip = subprocess.run(
        [str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", "--no-compile",
         "-c", str(ROOT / "constraints.txt"), *requirements],
        capture_output=True, text=True, timeout=1200,
    )  # fmt: skip
    assert pip.returncode == 0, pip.stderr[-4000:]
    if over is not None:
        assert sorted(p.name for p in site_packages(over).iterdir()) == before, (
            "pip changed the core venv"
        )
    return venv


def site_packages(venv: Path) -> Path:
    (path,) = (venv / "lib").glob("python3*/site-packages")
    return path


@pytest.fixture(scope="session")
def core_venv(tmp_path_factory: pytest.TempPathFactory, worker_id: str) -> Path:
    """A venv holding xembody's core dependencies only (no extras), built once per test run:
    pytest-xdist workers share it (the first builds it under a lock, the others wait)."""
    from filelock import FileLock

    root = tmp_path_factory.getbasetemp()
    root = root if worker_id == "master" else root.parent  # the run's folder, above the workers'
    base, done = root / "core-venv", root / "core-venv.done"
    with FileLock(str(root / "core-venv.lock")):
        if not done.exists():
            shutil.rmtree(base, ignore_errors=True)
            make_venv(base)
            done.touch()
    return base / "venv"


def test_the_core_without_extras_registers_normalizes_ingests_validates(
    core_venv: Path, tmp_path: Path
) -> None:
    from xembody.normalize.steps import steps_from_joints
    from xembody.robots.config import resolve_urdf
    from xembody.robots.register import build_config

    config, _, _ = build_config("z1arm", urdf=resolve_urdf(Z1), ee_link="gripperStator",
                                gripper_joints=["jointGripper"], gripper_width=(0.0, 0.08))  # fmt: skip
    t = np.arange(40)[:, None] / 20.0
    # inside the estimated workspace, at most 2 cm per step
    q = np.array([0.0, 1.8, -1.2, -0.6, 0.0, 0.0]) + 0.1 * np.sin(np.pi * t + np.arange(6))
    np.save(tmp_path / "q.npy", q)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    proc = subprocess.run(
        [str(core_venv / "bin" / "python"), "-c", textwrap.dedent(CORE_SCRIPT),
         str(tmp_path), Z1, ",".join(EXTRAS_ONLY)],
        capture_output=True, text=True, cwd=tmp_path, env=env, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-4000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["installed"] == [], f"extras installed in the core venv: {out['installed']}"
    grip = np.where(np.arange(len(q)) < len(q) // 2, -1.5, 0.0)
    steps = steps_from_joints(config, q, grip[:, None], (grip < -0.5).astype(float))
    # the same numbers as the full install computes
    np.testing.assert_array_equal(np.asarray(out["state"], np.float32), steps.state)
    np.testing.assert_array_equal(np.asarray(out["action"]), steps.scaled.scaled)
    code, text = out["ingest"]
    assert code == 0, text
    assert (tmp_path / "raw" / "z1arm" / "wipe" / "session_0.h5").is_file(), text
    code, text = out["validate"]
    assert code == 0, text
    report = json.loads((tmp_path / "validate.json").read_text(encoding="utf-8"))
    assert report["ok"] is True, text


#: Runs in a venv with the core and TensorFlow only (a training environment beside Octo or
#: OpenVLA): the kwargs of a build's version directory and ``standardize`` on a trajectory.
OXE_SCRIPT = """
import importlib.util, json, sys
from pathlib import Path

import numpy as np
import tensorflow as tf

from xembody.rlds.oxe import (
    octo_dataset_kwargs, openvla_dataset_kwargs, oxe_registry_entry, standardize, unscale_action,
)

data = Path(sys.argv[1])
octo = octo_dataset_kwargs("all", data)
vla = openvla_dataset_kwargs("all", data)
traj = {"observation": {"state": tf.zeros((3, 8), tf.float64)}, "action": tf.ones((3, 7))}
out = standardize(traj)
print(json.dumps({
    "octo_images": octo["image_obs_keys"], "vla_norm": vla["action_proprio_normalization_type"],
    "entry": oxe_registry_entry("all", data)["image_obs_keys"],
    "proprio": [str(out["observation"]["proprio"].dtype.name), out["observation"]["proprio"].shape[1]],
    "unscaled": unscale_action(np.ones(7)).tolist(),
    "installed": [m for m in sys.argv[2].split(",") if importlib.util.find_spec(m)],
}))
"""


def test_the_oxe_config_needs_only_tensorflow_and_the_core(
    core_venv: Path, tmp_path_factory: pytest.TempPathFactory
) -> None:
    """docs/consumers.md, "Light install": ``xembody.rlds.oxe`` in a venv with the core and
    ``tensorflow-cpu`` (the pinned one) only, no TFDS, simulator, torch, h5py or pyarrow."""
    from xembody.rlds.version import XDEMO_VERSION

    base = tmp_path_factory.mktemp("oxe")
    venv = make_venv(base, "tensorflow-cpu", over=core_venv)
    version_dir = base / "data" / "xdemo" / "all" / XDEMO_VERSION
    version_dir.mkdir(parents=True)
    (version_dir / "metadata.json").write_text(json.dumps({"cameras": []}), encoding="utf-8")
    (version_dir / "dataset_statistics.json").write_text("{}", encoding="utf-8")
    heavy = ("tensorflow_datasets", "mujoco", "robosuite", "gymnasium", "torch", "pyarrow",
             "cv2", "matplotlib", "minari")  # fmt: skip
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    proc = subprocess.run(
        [str(venv / "bin" / "python"), "-c", textwrap.dedent(OXE_SCRIPT), str(base / "data"),
         ",".join(heavy)],
        capture_output=True, text=True, cwd=base, env=env, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-4000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["installed"] == [], f"heavy packages in the training venv: {out['installed']}"
    assert out["octo_images"] == {"primary": None, "secondary": None, "wrist": None}
    assert out["entry"] == out["octo_images"] and out["vla_norm"] == "bounds_q99"
    assert out["proprio"] == ["float32", 8]
    assert out["unscaled"] == [0.05, 0.05, 0.05, 0.5, 0.5, 0.5, 1.0]
