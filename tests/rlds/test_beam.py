"""``xembody build --beam``: the same examples as the plain build, quiet output, atomic failure."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from small_build import CONFIG, IMAGE, STEPS, assert_same_examples, fail_make_example, read_all

from xembody.errors import DatasetError
from xembody.rlds.version import XDEMO_VERSION


def test_beam_two_workers_builds_the_same_examples_quietly(
    raw_dir: Path, plain: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    import json

    from xembody.cli import main

    data = tmp_path / "beam"
    argv = ["build", "--raw", str(raw_dir), "--data-dir", str(data), "--configs", CONFIG,
            "--image-size", str(IMAGE), "--beam", "--workers", "2"]  # fmt: skip
    assert main(argv) == 0
    out, err = capfd.readouterr()
    # one xembody bar per config (episodes/s), none of TFDS's, no Beam worker chatter
    assert f"xdemo/{CONFIG}: 100%" in err and "ep/s" in err
    for noise in ("Generating splits", "Shuffling", "apitools", "INFO:", "sdk_worker",
                  "Downloading and preparing"):  # fmt: skip
        assert noise not in err + out, noise
    beam_examples, plain_examples = read_all(data), read_all(plain)
    assert_same_examples(beam_examples, plain_examples)
    num_steps = sum(len(e["action"]) for e in plain_examples["train"].values())
    assert num_steps == STEPS * len(plain_examples["train"]) > 0
    version = Path("xdemo") / CONFIG / XDEMO_VERSION
    for name in ("dataset_statistics.json", "xembody_statistics.json", "quarantine.json"):
        assert (data / version / name).read_text() == (plain / version / name).read_text()
    a = json.loads((data / version / "metadata.json").read_text())
    assert a == json.loads((plain / version / "metadata.json").read_text())
    assert not [p for p in data.iterdir() if p.name.startswith(".xdemo-build-")]


def test_failed_beam_build_keeps_previous_version(
    raw_dir: Path, plain: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import shutil

    from xembody.rlds.build import build

    data = tmp_path / "data"
    shutil.copytree(plain, data)
    version_dir = data / "xdemo" / CONFIG / XDEMO_VERSION
    before = {p.name: p.read_bytes() for p in version_dir.iterdir()}
    # one in-memory DirectRunner worker runs in this process, so it calls the patched function
    calls = fail_make_example(monkeypatch, OSError("disk full (injected)"))
    with pytest.raises(Exception, match=r"disk full \(injected\)"):
        build(raw_dir, data_dir=data, configs=[CONFIG], image_size=IMAGE, beam=True, workers=1)
    assert calls["n"] >= 3
    assert {p.name: p.read_bytes() for p in version_dir.iterdir()} == before
    assert not [p for p in data.iterdir() if p.name.startswith(".xdemo-build-")]
    assert_same_examples(read_all(data), read_all(plain))


def test_beam_pipeline_options_pass_through() -> None:
    from xembody.rlds.build import beam_pipeline_options

    local = beam_pipeline_options(2).get_all_options()
    assert local["runner"] == "DirectRunner" and local["direct_num_workers"] == 2
    assert local["direct_running_mode"] == "multi_processing"
    assert local["default_sdk_harness_log_level"] == "WARNING"
    assert beam_pipeline_options(1).get_all_options()["direct_running_mode"] == "in_memory"
    cluster = beam_pipeline_options(
        4, "runner=FlinkRunner --flink_master=host:8081 --parallelism=8", quiet=False
    ).get_all_options()
    assert cluster["runner"] == "FlinkRunner" and cluster["flink_master"] == "host:8081"
    assert cluster["parallelism"] == 8
    assert cluster["direct_num_workers"] == 1  # the local default, untouched
    assert cluster["default_sdk_harness_log_level"] is None
    mine = beam_pipeline_options(2, ["--direct_running_mode=multi_threading"]).get_all_options()
    assert mine["direct_running_mode"] == "multi_threading"


def test_beam_options_need_beam(raw_dir: Path, tmp_path: Path) -> None:
    from xembody.cli import main
    from xembody.rlds.build import build

    with pytest.raises(DatasetError, match="--beam-options: only used with --beam"):
        build(raw_dir, data_dir=tmp_path, configs=[CONFIG], beam_options="runner=DirectRunner")
    assert main(["build", "--raw", str(raw_dir), "--beam-options", "runner=X"]) == 2


def test_marker_counter_counts_each_episode_once() -> None:
    from xembody.rlds.progress import MarkerCounter, touch_marker

    class Bar:
        n = 0

        def update(self, k: int) -> None:
            self.n += k

    bar = Bar()
    counter = MarkerCounter(interval_s=0.01)
    counter.start(lambda: bar)
    for key in ("train/a", "train/b", "mini/a", "train/a"):  # a retried bundle re-marks train/a
        touch_marker(counter.directory, key)
    counter.stop()
    assert bar.n == 3 and not os.path.exists(counter.directory)
