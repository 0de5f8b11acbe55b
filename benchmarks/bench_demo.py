"""``make demo``'s stages (collect, build, validate, diagnose) on a fresh work dir: each stage's
wall seconds and the cores it used (CPU seconds of the process and its workers / wall seconds),
and the demo's diagnose phase with 2 workers against the same phase with 1.

Runs ``python -m xembody demo --workdir DIR`` (the demo's defaults, 2 workers) in a new process
and reads the ``demo-timings.json`` it writes. DIR is temporary, or ``$XEMBODY_BENCH_DEMO_WORKDIR``
(it must not exist yet, and is kept). Then runs the diagnose stage again, with the arguments it
records there but ``--workers 1`` and another ``--out``, as ``python -m xembody diagnose`` in a new
process (its start-up included); the two ``diagnose.json`` must be equal but for those two
settings. It takes as long as the demo plus a serial diagnose; ``python -m
benchmarks demo`` runs it alone.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks._table import BenchRow

STAGES = ("collect", "build", "validate", "diagnose")


def run() -> list[BenchRow]:
    from xembody.cli.demo import TIMINGS_FILE

    kept = os.environ.get("XEMBODY_BENCH_DEMO_WORKDIR")
    with tempfile.TemporaryDirectory(prefix="bench_demo_") as tmp:
        work = Path(kept) if kept else Path(tmp) / "demo"
        if kept and work.exists():
            raise RuntimeError(
                f"$XEMBODY_BENCH_DEMO_WORKDIR: {work} exists; the demo needs a fresh one"
            )
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "xembody", "demo", "--workdir", str(work)],
                       check=True, stdout=subprocess.DEVNULL)  # fmt: skip
        total = time.perf_counter() - start
        timings = json.loads((work / TIMINGS_FILE).read_text())
        serial = _serial_diagnose_seconds(timings["diagnose"]["argv"], work)
    rows = [
        BenchRow(
            f"make demo: {stage} CPU vs wall (ratio: cores used)",
            timings[stage]["cpu_s"],
            timings[stage]["wall_s"],
            "wall",
            "s",
        )
        for stage in STAGES
        if stage in timings
    ]
    cpu = sum(t["cpu_s"] for t in timings.values())
    rows.append(BenchRow("make demo: all stages + start-up, CPU vs wall (ratio: cores used)", cpu, total,
                         "wall", "s"))  # fmt: skip
    rows.append(BenchRow("make demo: diagnose, 2 workers vs 1", timings["diagnose"]["wall_s"],
                         serial, "1 worker", "s (lower is better)"))  # fmt: skip
    return rows


def _option(argv: list[str], name: str, value: str) -> list[str]:
    out = list(argv)
    out[out.index(name) + 1] = value
    return out


def _serial_diagnose_seconds(argv: list[str], work: Path) -> float:
    """Wall seconds of the demo's diagnose stage rerun with 1 worker; checks its output equal."""
    parallel_out = Path(argv[argv.index("--out") + 1])
    serial_out = work / "results-serial"
    serial = _option(_option(argv, "--workers", "1"), "--out", str(serial_out))
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "xembody", *serial], check=True,
                   stdout=subprocess.DEVNULL)  # fmt: skip
    seconds = time.perf_counter() - start
    docs = []
    for out in (parallel_out, serial_out):
        doc = json.loads((out / "diagnose.json").read_text())
        doc["config"].pop("workers")
        doc["config"].pop("out")
        docs.append(doc)
    if docs[0] != docs[1]:
        raise RuntimeError("the demo's diagnose with 1 worker differs from its run with 2 workers")
    return seconds


if __name__ == "__main__":
    from benchmarks._table import format_table

    print(format_table(run()))
