"""The audit corpus: robosuite recordings of three arms in every convention variant, audited.

Every convention of every variant is recovered where the data can tell it, undetermined where
it cannot (:func:`audit.corpus.cannot_tell`), and never answered wrongly. The tally is written to
``$XEMBODY_AUDIT_CORPUS_JSON`` when set (the numbers of the closing note).
"""

from __future__ import annotations

import json
import os
from collections import Counter
from pathlib import Path

from .corpus import VARIANTS
from .run_corpus import run_corpus
from .sim_recordings import ARMS


def test_corpus_covers_the_issue() -> None:
    assert len(ARMS) >= 3
    assert len({v.name.split("@")[0] for v in VARIANTS}) >= 40
    items = Counter(item for v in VARIANTS if len(v.items) == 1 for item in v.items)
    assert set(items) == {"1", "2", "3", "4", "5", "6", "7"}, items
    assert sum(len(v.items) >= 3 for v in VARIANTS if "@" not in v.name) >= 10
    assert {v.layout for v in VARIANTS} == {"rlds", "lerobot", "recordings"}
    assert {v.arm for v in VARIANTS} >= set(ARMS)
    # every Euler order, extrinsic and intrinsic, for the state
    assert sum(v.name.startswith("state-euler-") and v.name.count("-") == 3 for v in VARIANTS) == 24


def test_audit_recovers_every_variant(audit_sim: dict[str, object], tmp_path: Path) -> None:
    tally, problems, seconds = run_corpus(audit_sim, tmp_path)  # type: ignore[arg-type]
    summary = {**tally.to_dict(), "audit_seconds": seconds}
    target = os.environ.get("XEMBODY_AUDIT_CORPUS_JSON")
    if target:
        Path(target).write_text(json.dumps(summary, indent=2) + "\n")
    assert tally.variants == len(VARIANTS)
    assert tally.false == [], "\n".join(tally.false)
    assert problems == [], "\n".join(problems)
    assert tally.recovered == tally.determined >= 15 * len(VARIANTS)
