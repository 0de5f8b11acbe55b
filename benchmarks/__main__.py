"""Run every ``benchmarks/bench_*.py`` (its ``run() -> list[BenchRow]``) and print one table.

``python -m benchmarks [NAME ...]`` runs all benchmarks, or only ``bench_<NAME>.py``.
"""

from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path

from benchmarks._table import BenchRow, format_table


def main(argv: list[str] | None = None) -> int:
    wanted = set(sys.argv[1:] if argv is None else argv)
    rows: list[BenchRow] = []
    failed: list[str] = []
    for path in sorted(Path(__file__).resolve().parent.glob("bench_*.py")):
        name = path.stem[len("bench_") :]
        if wanted and name not in wanted:
            continue
        start = time.perf_counter()
        try:
            module = importlib.import_module(f"benchmarks.{path.stem}")
            rows.extend(module.run())
        except Exception as exc:  # report and go on with the other benchmarks
            failed.append(f"{path.name}: {type(exc).__name__}: {exc}")
        print(f"[{path.name}: {time.perf_counter() - start:.1f} s]", file=sys.stderr)
    print(format_table(rows))
    for line in failed:
        print(f"FAILED {line}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
