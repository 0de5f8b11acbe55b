"""Where traced policies first commanded the close, and how those rollouts ended: the
``xembody trace`` rollouts of one or more policies sorted by the TCP's offset from the cube at
the first close command, in the TCP's frame (x; y = the closing axis, negative towards the left
jaw, a one-jaw gripper's fixed jaw, the sign of ``xembody robots expert --aim-offset``; z = the
approach, negative above the cube), and by the yaw of its closing axis off the cube's nearest face
then. Tells an aim error towards a one-jaw gripper's fixed jaw from a close commanded too high,
beside the cube, or not at all, and a grasp turned off the cube's face (where a jaw close to the
TCP lands on the cube's top). Writes a ``{"columns", "rows"}`` table for ``xembody results
record`` (and each rollout's category)::

    python tools/trace_aim_table.py --out out/aim.json "LOO on z1_jaw=out/trace/traces.json" ...
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

#: the experts close with the TCP a few millimetres above the cube's centre
HIGH_MM = 15.0
SIDE_MM = 10.0
#: an aim this far towards the fixed jaw or further counts as towards it
FIXED_MM = -1.0
#: a grasp turned this far off the cube's face or further counts as turned
YAW_DEG = 15.0

Aim = Sequence[float]
CATEGORIES: tuple[tuple[str, Callable[[Aim], bool]], ...] = (
    (f"closed high (TCP > {HIGH_MM:g} mm above the cube)", lambda a: a[2] < -HIGH_MM),
    (
        f"closed beside the cube (|x| or |y| > {SIDE_MM:g} mm)",
        lambda a: max(abs(a[0]), abs(a[1])) > SIDE_MM,
    ),
    (f"closed at the cube, y < {FIXED_MM:g} mm (towards the fixed jaw)", lambda a: a[1] < FIXED_MM),
    (f"closed at the cube, y >= {FIXED_MM:g} mm", lambda a: True),
)
NEVER = "never closed"


def category(aim: Aim | None) -> str:
    """The first category (:data:`CATEGORIES`) the first close's TCP offset falls in."""
    if aim is None:
        return NEVER
    return next(name for name, test in CATEGORIES if test(aim))


def aim_table(policies: Sequence[tuple[str, list[dict[str, Any]]]]) -> dict[str, Any]:
    """One row per (label, traces): successes, then won/failed per category, then the aim along
    y of the successful closes."""
    import numpy as np

    from xembody.diagnose.trace import grasp_summary

    names = [NEVER, *(name for name, _ in CATEGORIES)]
    turned = [f"closed turned < {YAW_DEG:g} deg off the face", f"closed turned >= {YAW_DEG:g} deg"]
    columns = ["policy, rolled out on", "success", *names, *turned,
               "aim y at a successful first close: median (range) mm",
               "turn off the face at the first close, successes / failures: median (max) deg"]  # fmt: skip
    rows, rollouts = [], {}
    for label, traces in policies:
        cells = {n: [0, 0] for n in [*names, *turned]}
        ok_y, per = [], []
        yaws: tuple[list[float], list[float]] = ([], [])
        for t in traces:
            s = grasp_summary(t)
            aim = None if s is None else s["aim_mm"]
            yaw = None if s is None else s.get("yaw_deg")
            c = category(aim)
            lost = 0 if t["success"] else 1
            cells[c][lost] += 1
            if yaw is not None:
                cells[turned[abs(yaw) >= YAW_DEG]][lost] += 1
                yaws[lost].append(abs(float(yaw)))
            if t["success"] and aim is not None:
                ok_y.append(float(aim[1]))
            per.append({"rollout": t["rollout"], "outcome": t.get("outcome"), "aim_mm": aim,
                        "yaw_deg": yaw, "category": c})  # fmt: skip
        wins = sum(bool(t["success"]) for t in traces)
        y = f"{np.median(ok_y):+.1f} ({min(ok_y):+.1f} to {max(ok_y):+.1f})" if ok_y else "-"
        turn = " / ".join(f"{np.median(v):.1f} ({max(v):.1f})" if v else "-" for v in yaws)
        rows.append([label, f"{wins}/{len(traces)}",
                     *(f"{w} won, {f} failed" if w + f else "-" for w, f in cells.values()), y,
                     turn])  # fmt: skip
        rollouts[label] = per
    return {"columns": columns, "rows": rows, "rollouts": rollouts}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("::")[0].strip())
    ap.add_argument("--out", required=True, help="the table JSON to write")
    ap.add_argument(
        "policies", nargs="+", metavar="LABEL=TRACES", help="a label, '=', a traces.json"
    )
    args = ap.parse_args(argv)
    policies = []
    for spec in args.policies:
        label, _, path = spec.partition("=")
        policies.append((label, json.loads(Path(path).read_text(encoding="utf-8"))))
    table = aim_table(policies)
    Path(args.out).write_text(json.dumps(table, indent=1) + "\n", encoding="utf-8")
    for row in [table["columns"], *table["rows"]]:
        print(" | ".join(map(str, row)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
