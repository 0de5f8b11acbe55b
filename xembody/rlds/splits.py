"""Splits by collection session: train / val / test, and the views ``mini`` and ``test_<robot>``.

Rule (per embodiment; sessions are ``<robot>/<task>/session_<k>`` ids):

1. Each session gets ``u = int(sha256(session_id)[:16 hex], 16) / 2**64`` in ``[0, 1)``:
   ``u < 0.85`` -> train, ``0.85 <= u < 0.95`` -> val, ``u >= 0.95`` -> test. A session keeps its
   split when other sessions are added (unless rule 2 moved it).
2. Few sessions: if no session landed in train, the session with the smallest ``u`` moves to
   train. With 3 or more sessions, an empty test split, then an empty val split, takes the
   largest-``u`` session of the bigger of train and val (ties: train). So 1 session -> train;
   2 sessions -> train (+ val or test only if the hash puts one there); 3+ sessions -> at least
   one session in each of train, val and test.
3. ``mini``: the shortest prefix of train, in the order TFDS stored it (TFDS shuffles by a hash of
   the example key; deterministic), that holds :data:`MINI_EPISODES` episodes of every
   (embodiment, task) in train (all of a pair's episodes where it has fewer). A smoke-test subset.

Only train, val and test are TFDS splits, so ``split="all"`` (what Octo and OpenVLA read for
statistics) holds every episode exactly once. ``mini`` and ``test_<robot>`` are *views*, never
copies: ``mini = train[:k]`` (a TFDS slice) and ``test_<robot>`` = test filtered by
``episode_metadata/embodiment``. TFDS shuffling stays on (an ordered TFDS dataset refuses the
interleaved, file-shuffled reads of dlimp and ``shuffle_files=True``), so the builder reads the
stored train order back after writing. The views are in the dataset metadata (``split_views``:
``{view: {"split": <TFDS split string>, "embodiment": <filter or absent>}}``) and the card.
Splits without episodes are not declared (TFDS cannot write an empty split).
"""

from __future__ import annotations

import hashlib
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence

TRAIN, VAL, TEST, MINI = "train", "val", "test", "mini"
FRACTIONS: tuple[tuple[str, float], ...] = ((TRAIN, 0.85), (VAL, 0.10), (TEST, 0.05))
MINI_EPISODES = 2


def unit_hash(text: str) -> float:
    """``sha256(text)`` mapped to ``[0, 1)`` (first 64 bits)."""
    return int(hashlib.sha256(text.encode("utf-8")).hexdigest()[:16], 16) / 2.0**64


def _by_hash(u: float) -> str:
    edge = 0.0
    for name, fraction in FRACTIONS:
        edge += fraction
        if u < edge:
            return name
    return TEST


def assign_sessions(sessions: Iterable[tuple[str, str]]) -> dict[str, str]:
    """``{session_id: split}`` for ``(embodiment, session_id)`` pairs, by the module's rule."""
    per_robot: dict[str, set[str]] = defaultdict(set)
    for robot, session in sessions:
        per_robot[robot].add(session)
    out: dict[str, str] = {}
    for robot in sorted(per_robot):
        ranked = sorted(per_robot[robot], key=lambda s: (unit_hash(s), s))
        split = {s: _by_hash(unit_hash(s)) for s in ranked}
        if TRAIN not in split.values():
            split[ranked[0]] = TRAIN
        if len(ranked) >= 3:
            for wanted in (TEST, VAL):
                if wanted in split.values():
                    continue
                pools = {n: [s for s in ranked if split[s] == n] for n in (TRAIN, VAL, TEST)}
                donor = max((TRAIN, VAL), key=lambda n: len(pools[n]))  # ties: train
                split[pools[donor][-1]] = wanted
        out.update(split)
    return out


def split_names(assignment: Mapping[str, str]) -> list[str]:
    """The declared TFDS split names, in order (only non-empty ones; never a view)."""
    present = set(assignment.values())
    return [s for s in (TRAIN, VAL, TEST) if s in present]


def mini_prefix(train_order: Sequence[tuple[str, str]]) -> int:
    """``k`` of ``mini = train[:k]``: the shortest prefix of the stored train order
    ``[(group, episode_id)]`` (group = (embodiment, task)) that holds :data:`MINI_EPISODES`
    episodes of every group (all of a group's episodes where it has fewer)."""
    totals: dict[str, int] = defaultdict(int)
    for group, _ in train_order:
        totals[group] += 1
    need = {g: min(MINI_EPISODES, n) for g, n in totals.items()}
    seen: dict[str, int] = defaultdict(int)
    for k, (group, _) in enumerate(train_order, start=1):
        seen[group] += 1
        if all(seen[g] >= n for g, n in need.items()):
            return k
    return len(train_order)


def split_views(
    stored: Mapping[str, Sequence[tuple[str, str, str]]], pooled: bool
) -> dict[str, dict[str, str]]:
    """``{view: {"split": TFDS split string[, "embodiment": filter]}}``: ``mini`` and (``pooled``)
    ``test_<robot>``.

    ``stored``: per split, ``(embodiment, task, episode_id)`` in the order TFDS stored them.
    """
    views: dict[str, dict[str, str]] = {}
    train = stored.get(TRAIN, ())
    if train:
        k = mini_prefix([(f"{r}/{t}", e) for r, t, e in train])
        views[MINI] = {"split": f"{TRAIN}[:{k}]"}
    if pooled:
        for robot in sorted({r for r, _, _ in stored.get(TEST, ())}):
            views[f"{TEST}_{robot}"] = {"split": TEST, "embodiment": robot}
    return views


__all__ = [
    "FRACTIONS",
    "MINI",
    "MINI_EPISODES",
    "TEST",
    "TRAIN",
    "VAL",
    "assign_sessions",
    "mini_prefix",
    "split_names",
    "split_views",
    "unit_hash",
]
