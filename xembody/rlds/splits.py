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
3. ``mini``: per (embodiment, task), the :data:`MINI_EPISODES` train episodes with the smallest
   ``sha256(episode_id)`` (a deterministic subset of train, for smoke tests).

Only train, val and test are TFDS splits, so ``split="all"`` (what Octo and OpenVLA read for
statistics) holds every episode exactly once. ``mini`` and ``test_<robot>`` are *views*: TFDS
sub-split slices of those splits. The builder stores examples in a fixed order
(:func:`ordered_split`; TFDS shuffling is off): train starts with the ``mini`` episodes, so
``mini = train[:n]``; test is grouped by embodiment, so ``test_<robot> = test[a:b]``. The slices
are in the dataset metadata (``split_views``) and the card. Splits without episodes are not
declared (TFDS cannot write an empty split).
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


def mini_subset(train_episodes: Iterable[tuple[str, str, str]]) -> set[str]:
    """Episode ids of ``mini`` from ``(embodiment, task, episode_id)`` train episodes."""
    groups: dict[tuple[str, str], list[str]] = defaultdict(list)
    for robot, task, episode_id in train_episodes:
        groups[(robot, task)].append(episode_id)
    chosen: set[str] = set()
    for ids in groups.values():
        chosen.update(sorted(ids, key=lambda e: (unit_hash(e), e))[:MINI_EPISODES])
    return chosen


def split_names(assignment: Mapping[str, str]) -> list[str]:
    """The declared TFDS split names, in order (only non-empty ones; never a view)."""
    present = set(assignment.values())
    return [s for s in (TRAIN, VAL, TEST) if s in present]


def ordered_split(
    split: str, episodes: Iterable[tuple[str, str]], mini: Iterable[str] = ()
) -> list[str]:
    """The stored order of ``(embodiment, episode_id)`` pairs of one split (episode ids).

    train: the ``mini`` episodes first (by embodiment, then hash), then the rest by
    ``sha256(episode_id)`` (embodiments interleaved); test: grouped by embodiment (sorted), by hash
    inside; any other split: by hash.
    """
    chosen = set(mini)
    pairs = list(episodes)

    def by_hash(pair: tuple[str, str]) -> tuple[float, str]:
        return (unit_hash(pair[1]), pair[1])

    if split == TRAIN:
        head = sorted((p for p in pairs if p[1] in chosen), key=lambda p: (p[0], *by_hash(p)))
        tail = sorted((p for p in pairs if p[1] not in chosen), key=by_hash)
        return [p[1] for p in head + tail]
    if split == TEST:
        return [p[1] for p in sorted(pairs, key=lambda p: (p[0], *by_hash(p)))]
    return [p[1] for p in sorted(pairs, key=by_hash)]


def split_views(
    ordered: Mapping[str, Sequence[str]],
    embodiment_of: Mapping[str, str],
    mini: Iterable[str],
    pooled: bool,
) -> dict[str, str]:
    """``{view: TFDS split string}``: ``mini`` and (``pooled``) ``test_<robot>``.

    ``ordered``: the stored order of each split (:func:`ordered_split`).
    """
    views: dict[str, str] = {}
    n_mini = len(set(mini))
    train = list(ordered.get(TRAIN, ()))
    if n_mini:
        if set(train[:n_mini]) != set(mini):
            raise ValueError("split_views: train does not start with the mini episodes")
        views[MINI] = f"{TRAIN}[:{n_mini}]"
    if pooled:
        test = list(ordered.get(TEST, ()))
        for robot in sorted({embodiment_of[e] for e in test}):
            rows = [i for i, e in enumerate(test) if embodiment_of[e] == robot]
            if rows != list(range(rows[0], rows[-1] + 1)):
                raise ValueError(f"split_views: test episodes of {robot!r} are not contiguous")
            views[f"{TEST}_{robot}"] = f"{TEST}[{rows[0]}:{rows[-1] + 1}]"
    return views


__all__ = [
    "FRACTIONS",
    "MINI",
    "MINI_EPISODES",
    "TEST",
    "TRAIN",
    "VAL",
    "assign_sessions",
    "mini_subset",
    "ordered_split",
    "split_names",
    "split_views",
    "unit_hash",
]
