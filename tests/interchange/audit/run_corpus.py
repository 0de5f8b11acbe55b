"""Build every corpus variant and audit it: the tally and the problems (used by the test and by
``PYTHONPATH=tests/interchange python -m audit.run_corpus OUT [VARIANT ...]`` to reproduce the
numbers; ``XEMBODY_AUDIT_SIM_CACHE=DIR`` keeps the simulated episodes between runs)."""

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


if __name__ == "__main__":  # pragma: no cover - a reproduction script
    from .sim_recordings import cached_recordings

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
