"""``tfds build`` (TFDS's own build command) on the dataset folder ``xembody/rlds/datasets/xdemo``."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

from small_build import CONFIG, IMAGE, assert_same_examples, read_all

from xembody.rlds.version import XDEMO_VERSION

FOLDER = Path(__file__).resolve().parents[2] / "xembody" / "rlds" / "datasets" / "xdemo"


def test_tfds_names_the_module_xdemo_and_leaves_rlds_alone() -> None:
    from tensorflow_datasets.scripts.cli import build as tfds_build

    rlds_before = importlib.util.find_spec("rlds")
    builder_cls, kwargs = tfds_build._get_builder_cls_and_kwargs(str(FOLDER), has_imports=False)
    assert kwargs == {}
    assert builder_cls.__module__ == "xdemo.xdemo_dataset_builder"
    assert builder_cls.name == "xdemo"
    assert [c.name for c in builder_cls.BUILDER_CONFIGS][-1] == "all"
    assert "rlds" not in sys.modules or sys.modules["rlds"].__spec__ == rlds_before
    spec = importlib.util.find_spec("rlds")
    assert spec is not None and rlds_before is not None and spec.origin == rlds_before.origin
    assert "site-packages" in str(spec.origin)  # the rlds library, not xembody/rlds


def test_tfds_build_subprocess_matches_xembody_build(
    plain: Path, raw_dir: Path, tmp_path: Path
) -> None:
    data = tmp_path / "tfds_cli"
    env = {**os.environ, "XEMBODY_IMAGE_SIZE": str(IMAGE), "TF_CPP_MIN_LOG_LEVEL": "2"}
    env.pop("XEMBODY_RAW_DIR", None)
    proc = subprocess.run(
        [sys.executable, "-m", "xembody.rlds.tfds_build", str(FOLDER), "--config", CONFIG,
         "--data_dir", str(data), "--manual_dir", str(raw_dir)],
        capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    version_dir = data / "xdemo" / CONFIG / XDEMO_VERSION
    assert (version_dir / "dataset_statistics.json").exists()
    assert (version_dir / "xembody_statistics.json").exists()
    assert (version_dir / "DATASET_CARD.md").exists()
    assert_same_examples(read_all(data), read_all(plain))


def test_tfds_build_without_manual_dir_is_a_clear_error(tmp_path: Path) -> None:
    env = {**os.environ, "TF_CPP_MIN_LOG_LEVEL": "2"}
    env.pop("XEMBODY_RAW_DIR", None)
    proc = subprocess.run(
        [sys.executable, "-m", "xembody.rlds.tfds_build", str(FOLDER), "--config", CONFIG,
         "--data_dir", str(tmp_path / "d")],
        capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300,
    )  # fmt: skip
    assert proc.returncode != 0
    assert "no raw recordings: pass raw_dir, set $XEMBODY_RAW_DIR or --manual_dir" in proc.stderr
