"""Side by side: several ``xembody diagnose`` runs of the same task and robots, each with the
verdict of its build's ``xembody validate --json`` report.

One column per run; rows: the validator's verdict, each robot's closed-loop success per training
(single, pooled, pooled + one-hot, leave-one-out; cells as the diagnose records render them) and
each robot's pooled-vs-single verdict. Writes a results table (``{"columns", "rows"}``) for
``xembody results record``::

    python tools/compare_diagnoses.py --labels xdemo,naive,card \\
        --diagnose out/e2e/{xdemo,naive,card}/results/diagnose.json \\
        --validation out/e2e/{xdemo,naive,card}/validation.json --out out/e2e/e2e-table.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from xembody.results.views import success_cells, verdict_cell


def validation_cell(report: dict[str, Any]) -> str:
    counts = report["counts"]
    verdict = "OK" if report["ok"] else "FAILS"
    return f"{verdict}: {counts['error']} errors, {counts['warning']} warnings"


def table(
    runs: list[dict[str, Any]], reports: list[dict[str, Any]], labels: list[str]
) -> dict[str, Any]:
    robots = list(runs[0]["config"]["robots"])
    for label, run in zip(labels, runs, strict=True):
        config = run["config"]
        if list(config["robots"]) != robots or config["task"] != runs[0]["config"]["task"]:
            raise SystemExit(f"{label}: another task or robots than {labels[0]}'s")
    rows: list[list[Any]] = []
    if reports:
        rows.append(["validate " + reports[0]["dataset"], *map(validation_cell, reports)])
    cells = [success_cells(run) for run in runs]
    trainings = [t for c in cells for t in c]
    for robot in robots:
        for training in dict.fromkeys(trainings):
            row = [c.get(training, {}).get(robot, "-") for c in cells]
            if any(x != "-" for x in row):
                rows.append([f"{robot}: {training}", *row])
        verdicts = [{v["robot"]: v for v in run["verdicts"]}.get(robot) for run in runs]
        rows.append(
            [
                f"{robot}: pooled vs single",
                *("-" if v is None else verdict_cell(v) for v in verdicts),
            ]
        )
    return {"columns": ["", *labels], "rows": rows}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--diagnose", nargs="+", type=Path, required=True, help="diagnose.json")
    parser.add_argument("--validation", nargs="*", type=Path, default=[], help="validate --json")
    parser.add_argument("--labels", required=True, help="one name per run, comma-separated")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    labels = args.labels.split(",")
    if len(labels) != len(args.diagnose):
        parser.error(f"--labels: {len(labels)} names for {len(args.diagnose)} runs")
    if args.validation and len(args.validation) != len(args.diagnose):
        parser.error(f"--validation: {len(args.validation)} reports for {len(labels)} runs")
    runs = [json.loads(p.read_text()) for p in args.diagnose]
    reports = [json.loads(p.read_text()) for p in args.validation]
    args.out.write_text(json.dumps(table(runs, reports, labels), indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
