"""``xembody demo`` end to end at a tiny size: every stage runs, and ``demo-timings.json`` records
each stage's wall time, CPU time and arguments, which rerun the stage."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from xembody.cli import main as cli
from xembody.cli.demo import TIMINGS_FILE

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

STAGES = ["collect", "build", "validate", "diagnose"]


def _option(argv: list[str], name: str, value: str) -> list[str]:
    out = list(argv)
    out[out.index(name) + 1] = value
    return out


def test_demo_times_each_stage_and_records_arguments_that_rerun_it(tmp_path: Path) -> None:
    work = tmp_path / "demo"
    code = cli(
        ["demo", "--workdir", str(work), "--robots", "panda,ur5e", "--episodes", "6",
         "--sessions", "3", "--steps", "40", "--eval-rollouts", "1", "--workers", "2",
         "--no-progress"]
    )  # fmt: skip
    assert code == 0
    timings = json.loads((work / TIMINGS_FILE).read_text())
    assert list(timings) == STAGES
    for name, stage in timings.items():
        assert stage["argv"][0] == name
        assert stage["wall_s"] > 0 and stage["cpu_s"] > 0
        assert stage["cores"] == pytest.approx(stage["cpu_s"] / stage["wall_s"], abs=0.01)
    # the diagnose stage's recorded arguments, with 1 worker and another --out: the same result
    argv = timings["diagnose"]["argv"]
    serial_out = tmp_path / "serial"
    assert cli(_option(_option(argv, "--workers", "1"), "--out", str(serial_out))) == 0
    docs = []
    for out in (Path(argv[argv.index("--out") + 1]), serial_out):
        doc = json.loads((out / "diagnose.json").read_text())
        assert doc["config"].pop("workers") in (1, 2)
        doc["config"].pop("out")
        docs.append(doc)
    assert docs[0] == docs[1]
    assert docs[0]["runs"], "the diagnostic trained no policy"
