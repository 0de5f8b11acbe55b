"""Run every ``benchmarks/bench_*.py`` (its ``run() -> list[BenchRow]``) and print one table.

``python -m benchmarks [NAME ...] [--json FILE]`` runs all benchmarks, or only
``bench_<NAME>.py``; ``--json FILE`` also writes the table as ``{"columns": [...], "rows": [[cells
as printed], ...], "raw": [{figure, xembody, baseline, baseline_name, unit, ratio}, ...]}`` (for
``xembody results record``).
"""

from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path

from benchmarks._table import HEADER, BenchRow, format_table, table_cells


def _names() -> dict[str, Path]:
    """Every benchmark's name (``bench_<NAME>.py``) and file, sorted by name."""
    files = sorted(Path(__file__).resolve().parent.glob("bench_*.py"))
    return {path.stem[len("bench_") :]: path for path in files}


def main(argv: list[str] | None = None) -> int:
    import argparse

    available = _names()
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks", description="Run the benchmarks and print one table."
    )
    parser.add_argument(
        "names", nargs="*", metavar="NAME",
        help=f"benchmarks to run (default: all): {', '.join(available)}",
    )  # fmt: skip
    parser.add_argument("--json", metavar="FILE", help="also write the table as JSON to FILE")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.names) - set(available))
    if unknown:
        parser.error(f"unknown benchmark {', '.join(unknown)}; expected {', '.join(available)}")
    json_path = args.json
    wanted = set(args.names)
    rows: list[BenchRow] = []
    failed: list[str] = []
    for name, path in available.items():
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
    if json_path is not None:
        import dataclasses
        import json

        from xembody._atomic import atomic_write_text

        doc = {
            "columns": list(HEADER),
            "rows": [list(cells) for cells in table_cells(rows)],
            "raw": [{**dataclasses.asdict(r), "ratio": r.ratio} for r in rows],
        }
        atomic_write_text(json_path, json.dumps(doc, indent=2) + "\n")
    for line in failed:
        print(f"FAILED {line}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
