"""Build every corpus variant and audit it: the tally and the problems (used by the test and by
``PYTHONPATH=tests/interchange python -m audit.run_corpus OUT [VARIANT ...]`` to reproduce the
numbers; ``XEMBODY_AUDIT_SIM_CACHE=DIR`` keeps the simulated episodes between runs;
``python -m audit.run_corpus --table SUMMARY.json TABLE.json`` turns a run's summary into the
results table of docs/audit.md)."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .corpus import VARIANTS, Tally, Variant, build_variant, check
from .sim_recordings import SimEpisode, clean_episode


def run_corpus(
    sim: Mapping[str, Sequence[SimEpisode]],
    out: Path,
    variants: Sequence[Variant] = VARIANTS,
) -> tuple[Tally, list[str], dict[str, Any]]:
    """Audit every variant; returns the tally, the problems and per-variant timings."""
    from xembody.interchange.audit import audit
    from xembody.robots.registry import load_registry

    registry = load_registry()
    tally = Tally()
    problems: list[str] = []
    seconds: dict[str, Any] = {}
    for variant in variants:
        key = "panda-yaw" if variant.motion == "yaw" else variant.arm
        episodes = sim[key]
        config = registry[variant.arm]
        clean = [clean_episode(config, e) for e in episodes]
        truth, path = build_variant(variant, clean, [e.gripper_qpos for e in episodes], out)
        started = time.perf_counter()
        result = audit(path, robot=variant.arm if variant.joints else None)
        seconds[variant.name] = round(time.perf_counter() - started, 3)
        problems += check(result, variant, truth, tally)
    return tally, problems, seconds


def corpus_table(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The tally of a corpus run (``summary``: :meth:`Tally.to_dict`) as a results table."""
    from collections import Counter

    from .sim_recordings import ARMS, EPISODES, STEPS

    layouts = Counter(v.layout for v in VARIANTS)
    distinct = [v for v in VARIANTS if "@" not in v.name]
    rows = [
        ["datasets written and audited", summary["variants"]],
        ["distinct convention variants", len(distinct)],
        ["of them combinations of three or more items", sum(len(v.items) >= 3 for v in distinct)],
        ["arms", ", ".join(ARMS)],
        ["episodes per arm x steps", f"{EPISODES} x {STEPS}"],
        ["layouts (datasets)", ", ".join(f"{k} {n}" for k, n in sorted(layouts.items()))],
        ["findings determined", summary["determined"]],
        ["findings recovered (right)", summary["recovered"]],
        ["findings undetermined (the data cannot tell)", summary["undetermined"]],
        ["false answers", summary["false_answers"]],
        ["undetermined where the data can tell", len(summary["not_recovered"])],
    ]
    return {"columns": ["measure", "value"], "rows": rows,
            "tally": {k: v for k, v in summary.items() if k != "audit_seconds"}}  # fmt: skip


if __name__ == "__main__":  # pragma: no cover - a reproduction script
    from .sim_recordings import cached_recordings

    if sys.argv[1:2] == ["--table"]:  # convert a finished run's summary into the results table
        table = corpus_table(json.loads(Path(sys.argv[2]).read_text()))
        Path(sys.argv[3]).write_text(json.dumps(table, indent=2) + "\n")
        raise SystemExit(0)
    target = Path(sys.argv[1] if len(sys.argv) > 1 else "out/audit-corpus")
    names = set(sys.argv[2:])
    chosen = [v for v in VARIANTS if not names or v.name in names]
    sim = cached_recordings(target / "sim")
    tally, problems, seconds = run_corpus(sim, target / "variants", chosen)
    for p in problems:
        print(p)
    summary = {**tally.to_dict(), "audit_seconds": seconds}
    (target / "corpus.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps({k: v for k, v in summary.items() if k not in ("audit_seconds",)}, indent=1))
