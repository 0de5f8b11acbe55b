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


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    json_path = None
    if "--json" in args:
        at = args.index("--json")
        if at + 1 >= len(args):
            print("--json: expected a file name", file=sys.stderr)
            return 2
        json_path = args[at + 1]
        del args[at : at + 2]
    wanted = set(args)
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
