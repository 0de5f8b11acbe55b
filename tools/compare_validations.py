"""Side by side: the findings of several ``xembody validate --json`` reports of one dataset layout.

One row per (check, embodiment) that is not ``ok`` in at least one report (or every row with
``--all``), one column per report with its status (``ok``, ``warn``, ``ERROR``, ``n/a``), and a
last row with each report's totals. Writes a results table (``{"columns", "rows"}``) for
``xembody results record``::

    python tools/compare_validations.py --labels xdemo,naive,card \\
        out/e2e/xdemo/validation.json out/e2e/naive/validation.json \\
        out/e2e/card/validation.json --out out/e2e/validation-table.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

STATUS = {"error": "ERROR", "warning": "warn", "info": "ok", "n/a": "n/a"}
#: worst first: a (check, embodiment) with several findings shows its worst
ORDER = ("error", "warning", "n/a", "info")


def statuses(report: dict[str, Any]) -> dict[tuple[str, str], str]:
    """``{(check, embodiment): worst severity}`` of one report."""
    out: dict[tuple[str, str], str] = {}
    for finding in report["findings"]:
        key = (finding["check"], finding["embodiment"])
        severity = finding["severity"]
        if key not in out or ORDER.index(severity) < ORDER.index(out[key]):
            out[key] = severity
    return out


def table(reports: list[dict[str, Any]], labels: list[str], everything: bool) -> dict[str, Any]:
    per = [statuses(r) for r in reports]
    keys: list[tuple[str, str]] = []
    for s in per:
        keys += [k for k in s if k not in keys]
    rows: list[list[Any]] = []
    for key in keys:
        cells = [STATUS[s[key]] if key in s else "-" for s in per]
        if everything or any(c != "ok" for c in cells):
            rows.append([key[0], key[1], *cells])
    totals = []
    for s in per:
        counts = {sev: sum(v == sev for v in s.values()) for sev in ORDER}
        totals.append(
            f"{counts['error']} errors, {counts['warning']} warnings, {counts['info']} ok, "
            f"{counts['n/a']} n/a"
        )
    rows.append(["total", "", *totals])
    return {"columns": ["check", "embodiment", *labels], "rows": rows}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("reports", nargs="+", type=Path, help="validate --json files")
    parser.add_argument("--labels", required=True, help="one name per report, comma-separated")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--all", action="store_true", help="also the rows that are ok everywhere")
    args = parser.parse_args()
    labels = args.labels.split(",")
    if len(labels) != len(args.reports):
        parser.error(f"--labels: {len(labels)} names for {len(args.reports)} reports")
    reports = [json.loads(p.read_text()) for p in args.reports]
    args.out.write_text(json.dumps(table(reports, labels, args.all), indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
