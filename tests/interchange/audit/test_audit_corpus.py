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


def test_commanded_actions_are_never_answered_wrongly(
    audit_sim: dict[str, object], tmp_path: Path
) -> None:
    """The same episodes stored with the commands the controller received (xdemo's scaled
    action, reached over several steps): what the audit answers is right, the rest undetermined."""
    from xembody.interchange.audit import audit
    from xembody.normalize.conventions import Conventions, to_foreign
    from xembody.robots.registry import load_registry

    from .sim_recordings import clean_episode, script
    from .writers import write

    arm = ARMS[0]
    sim = audit_sim[arm]
    config = load_registry()[arm]
    episodes = []
    for i, e in enumerate(sim):  # type: ignore[attr-defined]
        state = to_foreign(Conventions.xdemo(), clean_episode(config, e)).state
        episodes.append({"state": state, "actions": script(len(e.command), i),
                         "joint_positions": e.joints, "gripper_qpos": e.gripper_qpos})  # fmt: skip
    result = audit(write("recordings", tmp_path, episodes), robot=arm)
    truth = {"action.kind": "ee_delta", "action.lag": 1, "action.frame": "base",
             "action.rotation": "euler_xyz_extrinsic", "action.gripper.index": 6,
             "action.gripper.polarity": "open_high", "action.gripper.mode": "absolute"}  # fmt: skip
    for name, value in truth.items():
        finding = result.finding(name) if any(f.field == name for f in result.findings) else None
        assert finding is None or not finding.determined or finding.value == value, finding
    assert result.finding("action.gripper.index").value == 6
    assert result.finding("action.kind").confidence != "high"  # a filter fit, not an exact one
    translation = result.finding("action.translation")
    if translation.determined:
        assert translation.value[0] == "m" and translation.value[1].scale == (0.05,) * 3
