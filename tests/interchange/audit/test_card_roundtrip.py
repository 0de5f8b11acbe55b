"""``audit --card`` + ``ingest --card`` + the build reproduce the clean build (issue 32, item 6).

Every variant of the audit corpus (robosuite recordings of three arms in foreign conventions, in
all three layouts) is audited, its card written and read back, and the dataset ingested with that
card (:func:`xembody.interchange.ingest.ingest_card`, the real files). Where the card determines
everything the conversion needs, the builder's own conversion of the ingested recordings
(:func:`xembody.rlds.convert.convert_numeric`) equals the clean build's state and action to 1e-6
in metres, radians and the opening (a variant at another rate than the robot's is resampled: its
states agree at the foreign samples).
Where it does not (the data cannot tell), ingest refuses, naming a field the card leaves
undetermined, and writes nothing; stating those fields' truth in the card (as a person would,
``xembody card set``) then reproduces the clean build too. ``$XEMBODY_CARD_ROUNDTRIP_JSON``
receives the counts (the numbers of the closing note).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from xembody.normalize.card import load_card, write_card
from xembody.normalize.conventions import Conventions

from .corpus import VARIANTS, Variant, build_variant
from .sim_recordings import SimEpisode, clean_episode

TOLERANCE = 1e-6


def _clean_build(config: Any, sim: SimEpisode) -> tuple[np.ndarray, np.ndarray]:
    """State and action the builder stores for the clean recording."""
    from xembody.collect.recording import Episode, EpisodeMeta
    from xembody.rlds.convert import convert_numeric

    T = sim.joints.shape[0]
    common = np.zeros((T, 7))
    common[:, 6] = sim.command
    episode = Episode(
        meta=EpisodeMeta.for_robot(config, task="Lift", session=0, episode_id=0),
        joint_positions=sim.joints, joint_velocities=np.zeros_like(sim.joints),
        gripper_qpos=sim.gripper_qpos, raw_action=np.zeros((T, 1)), common_action=common,
        timestamps=sim.timestamps, reward=np.zeros(T), object_state=np.zeros((T, 0)),
    )  # fmt: skip
    numeric = convert_numeric(config, episode)
    return numeric.state, numeric.action


def _ingested(raw: Path, config: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    from xembody.collect.recording import list_recordings, read_recording
    from xembody.rlds.convert import convert_numeric

    out = []
    for path in list_recordings(raw):
        for episode in read_recording(path, images=False, sim=False):
            numeric = convert_numeric(config, episode)
            out.append((numeric.state, numeric.action))
    return out


def _truth_of(conventions: Conventions, truth: Conventions, fields: Sequence[str]) -> Conventions:
    """``conventions`` with each dotted field of ``fields`` set to its value in ``truth``."""

    def put(obj: Any, ref: Any, path: list[str]) -> Any:
        head, *rest = path
        value = (
            getattr(ref, head) if not rest else put(getattr(obj, head), getattr(ref, head), rest)
        )
        return replace(obj, **{head: value})

    out = conventions
    for name in fields:
        out = put(out, truth, name.split("."))
    return out


#: xdemo's stored action scale (0.05 m, 0.5 rad per 1.0; the gripper opening unscaled)
BOUNDS = np.array([0.05] * 3 + [0.5] * 3 + [1.0])


def _compare(
    variant: Variant, config: Any, truth: Conventions, sims: Sequence[SimEpisode], raw: Path
) -> tuple[float, float]:
    """The largest difference between the ingested and the clean build: ``(state and action in
    metres, radians and opening; the stored, scaled action)``.

    The variants are stored as float32, as public datasets are: a float32 joint moves the TCP by
    up to ~1e-7 m, which the stored action's scale (1 / 0.05 m) turns into ~3e-6.
    """
    ingested = _ingested(raw, config)
    assert len(ingested) == len(sims), variant.name
    worst = scaled = 0.0
    resampled = abs(float(truth.control_hz) - config.control_hz) > 1e-9  # type: ignore[arg-type]
    for sim, (state, action) in zip(sims, ingested, strict=True):
        clean_state, clean_action = _clean_build(config, sim)
        if resampled:
            every = round(config.control_hz / float(truth.control_hz))  # type: ignore[arg-type]
            # the foreign samples are the clean steps, now `every` robot steps apart
            samples = state[::every][: clean_state.shape[0]]
            assert samples.shape == clean_state.shape, variant.name
            worst = max(worst, float(np.abs(samples - clean_state).max()))
            continue
        assert state.shape == clean_state.shape, variant.name
        worst = max(worst, float(np.abs(state - clean_state).max()))
        difference = np.abs(action.astype(np.float64) - clean_action)
        worst = max(worst, float((difference * BOUNDS).max()))
        scaled = max(scaled, float(difference.max()))
    return worst, scaled


def _ingest(card_path: Path, variant_path: Path, raw: Path, config: Any) -> Any:
    from xembody.interchange.ingest import ingest_card

    return ingest_card(card_path, variant_path, raw, robot=config.name, task="Lift", session=0)


def test_audit_card_ingest_build_reproduce_the_clean_build(
    audit_sim: Mapping[str, Sequence[SimEpisode]], tmp_path: Path
) -> None:
    from xembody.interchange.audit import audit
    from xembody.interchange.ingest.card import CardConventionError
    from xembody.robots.registry import load_registry

    registry = load_registry()
    reproduced: list[str] = []
    refused: dict[str, str] = {}
    impossible: dict[str, str] = {}
    failures: list[str] = []
    worst_all = worst_scaled = 0.0
    for variant in VARIANTS:
        key = "panda-yaw" if variant.motion == "yaw" else variant.arm
        sims = audit_sim[key]
        config = registry[variant.arm]
        clean = [clean_episode(config, e) for e in sims]
        truth, path = build_variant(variant, clean, [e.gripper_qpos for e in sims], tmp_path / "v")
        result = audit(path, robot=variant.arm if variant.joints else None)
        card_path = write_card(
            result.card(robot=config if variant.joints else None),
            tmp_path / f"{variant.name}.card.json",
        )
        raw = tmp_path / "raw" / variant.name
        card = load_card(card_path)
        try:
            _ingest(card_path, path, raw, config)
        except CardConventionError as exc:
            named = [f for f in card.undetermined() if f"'{f}'" in str(exc)]
            if not named:
                failures.append(
                    f"{variant.name}: refused without naming an undetermined field: {exc}"
                )
                continue
            assert not raw.exists(), f"{variant.name}: a refused ingest wrote {raw}"
            refused[variant.name] = named[0]
            # what a person who knows the data states by hand: the truth of what was open
            open_fields = [f.removeprefix("conventions.") for f in card.undetermined()]
            stated = replace(card, conventions=_truth_of(card.conventions, truth, open_fields))
            card_path = write_card(stated, card_path)
            try:
                _ingest(card_path, path, raw, config)
            except CardConventionError as again:
                # the truth stated, still too little (an end-effector-only episode needs the
                # finger gap, which this variant's state does not hold)
                assert not raw.exists(), f"{variant.name}: a refused ingest wrote {raw}"
                impossible[variant.name] = str(again)
                continue
        worst, scaled = _compare(variant, config, truth, sims, raw)
        worst_scaled = max(worst_scaled, scaled)
        if worst > TOLERANCE:
            failures.append(
                f"{variant.name}: ingested build differs from the clean one by {worst:.3g}"
            )
        else:
            reproduced.append(variant.name)
            worst_all = max(worst_all, worst)
    direct = [v for v in reproduced if v not in refused]
    rows = [
        ["datasets audited, carded and ingested", len(VARIANTS)],
        ["reproduced from the audit's card as written", len(direct)],
        ["reproduced after stating what the data cannot tell", len(reproduced) - len(direct)],
        ["refused, naming the field (no finger gap to ingest)", len(impossible)],
        ["largest difference, state and action (m, rad, opening)", f"{worst_all:.1e}"],
        ["largest difference, stored (scaled) action", f"{worst_scaled:.1e}"],
        ["tolerance", f"{TOLERANCE:g}"],
    ]
    summary = {
        "columns": ["measure", "value"],
        "rows": rows,
        "refused_fields": refused,
        "cannot_be_ingested": impossible,
    }
    target = os.environ.get("XEMBODY_CARD_ROUNDTRIP_JSON")
    if target:
        Path(target).write_text(json.dumps(summary, indent=2) + "\n")
    assert failures == [], "\n".join(failures)
    assert len(reproduced) + len(impossible) == len(VARIANTS)
    # every variant with joints holds enough; those without are refused, naming a field, until
    # a person states what the data cannot tell
    for variant in VARIANTS:
        if variant.joints:
            assert variant.name in reproduced, variant.name
        else:
            assert variant.name in refused, variant.name
    assert set(impossible) == {"ee-only-no-state-gripper"}, impossible
    assert "conventions.state.gripper.index" in impossible["ee-only-no-state-gripper"]
