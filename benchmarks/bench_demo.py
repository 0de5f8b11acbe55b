"""``make demo``'s stages (collect, build, validate, diagnose) on a fresh work dir: each stage's
wall seconds and the cores it used (CPU seconds of the process and its workers / wall seconds).

Runs ``python -m xembody demo --workdir <temporary dir>`` (the demo's defaults) in a new process
and reads the ``demo-timings.json`` it writes. It takes as long as the demo itself; ``python -m
benchmarks demo`` runs it alone.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks._table import BenchRow

STAGES = ("collect", "build", "validate", "diagnose")


def run() -> list[BenchRow]:
    from xembody.cli.demo import TIMINGS_FILE

    with tempfile.TemporaryDirectory(prefix="bench_demo_") as tmp:
        work = Path(tmp) / "demo"
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "xembody", "demo", "--workdir", str(work)],
                       check=True, stdout=subprocess.DEVNULL)  # fmt: skip
        total = time.perf_counter() - start
        timings = json.loads((work / TIMINGS_FILE).read_text())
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
    return rows


if __name__ == "__main__":
    from benchmarks._table import format_table

    print(format_table(run()))
