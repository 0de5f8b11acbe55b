"""Markdown tables rendered from a record's output JSON, by the record's kind.

Kinds (``KINDS``) and their views (the first of each kind is its default):

- ``diagnose`` (a ``diagnose.json``): ``success`` (closed-loop success per training and robot,
  each seed's rate in parentheses; for a low-data run the target's single and pooled policies),
  ``verdicts`` (pooled vs single per robot, closed loop and offline), ``summary`` (one row per
  robot: single, pooled, verdict, leave-one-out), ``alignment`` (the sentence naming the
  largest misalignment), ``failures`` (the phase
  each failed rollout failed in), ``config`` (the experiment's settings).
- ``table`` (any JSON object with ``columns`` and ``rows``, e.g. a bench JSON): ``table``,
  ``brief`` (its first :data:`BRIEF_COLUMNS` columns, for a page that shows the rest elsewhere).

A view is a function of the output mapping that returns the table's lines. Percentages are
rounded to whole points, p-values to 3 decimals, MSE ratios to 2: the same formats the
diagnostic prints.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from xembody.errors import ResultRecordError

View = Callable[[Mapping[str, Any]], list[str]]


def markdown_table(rows: Sequence[Sequence[object]]) -> list[str]:
    """A markdown table: ``rows[0]`` is the header."""
    if not rows:
        return []
    cells = [[str(c).replace("|", "\\|") for c in row] for row in rows]
    lines = ["| " + " | ".join(cells[0]) + " |", "|" + "---|" * len(cells[0])]
    lines += ["| " + " | ".join(row) + " |" for row in cells[1:]]
    return lines


def pct(rate: float) -> str:
    """A rate in [0, 1] as whole percentage points: ``0.963 -> '96%'``."""
    return f"{100 * rate:.0f}%"


def _rate(proportion: Mapping[str, Any]) -> float:
    trials = proportion["trials"]
    return float(proportion["successes"]) / trials if trials else float("nan")


def _cell(run: Mapping[str, Any], robot: str) -> str:
    success = run.get("success", {}).get(robot)
    if success is None:
        return "-"
    seeds = run.get("seed_success", {}).get(robot, [])
    text = pct(_rate(success))
    if len(seeds) > 1:
        text += " (" + "/".join(f"{100 * s:.0f}" for s in seeds) + ")"
    return text


_KIND_LABELS = (
    ("single", "single"),
    ("pooled", "pooled"),
    ("pooled-onehot", "pooled + one-hot"),
    ("leave-one-out", "leave-one-out"),
)


def _runs(output: Mapping[str, Any], kind: str, robot: str) -> list[Mapping[str, Any]]:
    """The runs of ``kind`` evaluated on ``robot`` (single: trained on ``robot`` alone)."""
    found = []
    for run in output["runs"]:
        if run["kind"] != kind or robot not in run.get("success", {}):
            continue
        if kind == "single" and list(run["train_robots"]) != [robot]:
            continue
        found.append(run)
    return found


def success_cells(output: Mapping[str, Any]) -> dict[str, dict[str, str]]:
    """``{training label: {robot: success cell}}`` of a full-data diagnose run: the trainings
    that were run (single, pooled, pooled + one-hot, leave-one-out), ``-`` where a training is
    not evaluated on a robot."""
    robots = list(output["config"]["robots"])
    cells: dict[str, dict[str, str]] = {}
    for kind, label in _KIND_LABELS:
        row = {}
        for r in robots:
            runs = _runs(output, kind, r)
            row[r] = _cell(runs[0], r) if runs else "-"
        if any(c != "-" for c in row.values()):
            cells[label] = row
    return cells


def verdict_cell(verdict: Mapping[str, Any]) -> str:
    """A pooled-vs-single verdict in one cell: ``'no significant difference (+5, p=0.548)'``."""
    return f"{verdict['label']} ({verdict['difference_points']:+.0f}, p={verdict['p_value']:.3f})"


def diagnose_success(output: Mapping[str, Any]) -> list[str]:
    config = output["config"]
    robots = list(config["robots"])
    if config.get("target_episodes") is not None:
        return _lowdata_success(output)
    rows: list[list[str]] = [["training", *robots]]
    for label, row in success_cells(output).items():
        rows.append([label, *(row[r] for r in robots)])
    return markdown_table(rows)


def _lowdata_success(output: Mapping[str, Any]) -> list[str]:
    config = output["config"]
    k = config["target_episodes"]
    cap = config.get("episodes_per_robot")
    others = "the others' episodes" if cap is None else f"the others' first {cap}"
    rows: list[list[str]] = [
        ["target", f"single ({k} episodes)", f"pooled ({k} + {others})", "pooled - single", "p"]
    ]
    verdicts = {v["robot"]: v for v in output["verdicts"]}
    for r in config["robots"]:
        single = [run for run in _runs(output, "single", r) if run.get("target") == r]
        pooled = [run for run in _runs(output, "pooled", r) if run.get("target") == r]
        v = verdicts.get(r)
        rows.append(
            [
                r,
                _cell(single[0], r) if single else "-",
                _cell(pooled[0], r) if pooled else "-",
                "-" if v is None else f"{v['difference_points']:+.0f}",
                "-" if v is None else f"{v['p_value']:.3f}",
            ]
        )
    return markdown_table(rows)


def diagnose_verdicts(output: Mapping[str, Any]) -> list[str]:
    offline = {v["robot"]: v for v in output.get("offline_verdicts", [])}
    rows: list[list[str]] = [
        [
            "robot",
            "single",
            "pooled",
            "pooled - single",
            "p",
            "closed loop",
            "offline MSE pooled / single",
            "p (offline)",
            "offline",
        ]
    ]
    for v in output["verdicts"]:
        o = offline.get(v["robot"])
        rows.append(
            [
                v["robot"],
                pct(_rate(v["single"])),
                pct(_rate(v["pooled"])),
                f"{v['difference_points']:+.0f}",
                f"{v['p_value']:.3f}",
                v["label"],
                "-" if o is None or o["ratio"] is None else f"x{o['ratio']:.2f}",
                "-" if o is None or o["p_value"] is None else f"{o['p_value']:.3f}",
                "-" if o is None else o["label"],
            ]
        )
    return markdown_table(rows)


def diagnose_summary(output: Mapping[str, Any]) -> list[str]:
    """One row per robot: single, pooled, their difference and verdict, leave-one-out."""
    rows: list[list[str]] = [
        ["robot", "single", "pooled", "pooled - single", "verdict", "leave-one-out"]
    ]
    for v in output["verdicts"]:
        r = v["robot"]
        loo = _runs(output, "leave-one-out", r)
        rows.append(
            [
                r,
                pct(_rate(v["single"])),
                pct(_rate(v["pooled"])),
                f"{v['difference_points']:+.0f} (p={v['p_value']:.3f})",
                v["label"],
                pct(_rate(loo[0]["success"][r])) if loo else "-",
            ]
        )
    return markdown_table(rows)


def diagnose_alignment(output: Mapping[str, Any]) -> list[str]:
    """The alignment report's sentence naming the largest misalignment of the training data."""
    alignment = output.get("alignment")
    return [alignment["largest"] if alignment else "(no alignment report in this run)"]


def diagnose_failures(output: Mapping[str, Any]) -> list[str]:
    outcomes: list[str] = []
    for run in output["runs"]:
        for counts in run.get("failures", {}).values():
            outcomes += [o for o in counts if o not in outcomes]
    rows: list[list[str]] = [["training", "robot", *outcomes]]
    for run in output["runs"]:
        for robot, counts in run.get("failures", {}).items():
            rows.append(
                [
                    f"{run['name']} ({run['kind']})",
                    robot,
                    *(str(counts.get(o, 0)) for o in outcomes),
                ]
            )
    return markdown_table(rows)


_CONFIG_KEYS = (
    "task",
    "robots",
    "start",
    "steps",
    "budget",
    "eval_rollouts",
    "seeds",
    "seed",
    "history",
    "history_inputs",
    "chunk",
    "target_episodes",
    "episodes_per_robot",
    "onehot",
)


def diagnose_config(output: Mapping[str, Any]) -> list[str]:
    config = output["config"]
    rows: list[list[str]] = [["setting", "value"]]
    for key in _CONFIG_KEYS:
        if key not in config:
            continue
        value = config[key]
        if isinstance(value, list):
            value = ", ".join(str(v) for v in value)
        rows.append([key, "-" if value is None else str(value)])
    return markdown_table(rows)


def table_table(output: Mapping[str, Any]) -> list[str]:
    return markdown_table([list(output["columns"]), *(list(r) for r in output["rows"])])


#: the columns of a table record's ``brief`` view
BRIEF_COLUMNS = 4


def table_brief(output: Mapping[str, Any]) -> list[str]:
    n = BRIEF_COLUMNS
    return markdown_table([list(output["columns"])[:n], *(list(r)[:n] for r in output["rows"])])


KINDS: dict[str, dict[str, View]] = {
    "diagnose": {
        "success": diagnose_success,
        "verdicts": diagnose_verdicts,
        "summary": diagnose_summary,
        "alignment": diagnose_alignment,
        "failures": diagnose_failures,
        "config": diagnose_config,
    },
    "table": {"table": table_table, "brief": table_brief},
}


def detect_kind(output: Mapping[str, Any]) -> str:
    """``diagnose`` for a ``diagnose.json``, ``table`` for a JSON with ``columns`` and ``rows``."""
    if {"config", "runs", "verdicts"} <= set(output):
        return "diagnose"
    if {"columns", "rows"} <= set(output):
        return "table"
    raise ResultRecordError(
        f"kind: the output JSON is neither a diagnose.json (config, runs, verdicts) nor a table "
        f"(columns, rows); found keys {sorted(output)[:8]}"
    )


def render_view(kind: str, view: str | None, output: Mapping[str, Any]) -> list[str]:
    """The lines of ``view`` (default: the kind's first) of an output of ``kind``."""
    views = KINDS.get(kind)
    if views is None:
        raise ResultRecordError(f"kind: expected one of {sorted(KINDS)}, found {kind!r}")
    name = view or next(iter(views))
    fn = views.get(name)
    if fn is None:
        raise ResultRecordError(
            f"view: a {kind} record has the views {list(views)}, found {name!r}"
        )
    try:
        return fn(output)
    except (KeyError, TypeError, IndexError) as exc:
        raise ResultRecordError(
            f"view {kind}/{name}: the output JSON lacks what it needs ({exc!r})"
        ) from None


__all__ = [
    "KINDS",
    "detect_kind",
    "markdown_table",
    "pct",
    "render_view",
    "success_cells",
    "verdict_cell",
]
