"""Statistics-file checks: ``structure.statistics`` and ``structure.oxe_stats``.

``structure.statistics``: ``xembody_statistics.json`` counts, mean, min and max against the train
episodes. ``structure.oxe_stats``: ``dataset_statistics.json`` exactly in the Octo/OpenVLA layout,
its numbers equal to a recomputation on the train episodes.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from xembody.validate.context import Context
from xembody.validate.episodes import EpisodeData
from xembody.validate.report import ALL, Finding, check

#: Tolerances for the statistics files against the train episodes (float32 data).
STAT_ATOL = 1e-4


def _masked_stats(data: np.ndarray, rows: np.ndarray) -> dict[str, np.ndarray]:
    """Per-dimension mean/min/max of ``data  # (N, D)`` over the rows where ``rows  # (N, D)``."""
    out = {k: np.full(data.shape[1], np.nan) for k in ("mean", "min", "max")}
    for d in range(data.shape[1]):
        x = data[rows[:, d], d]
        if x.size:
            out["mean"][d], out["min"][d], out["max"][d] = x.mean(), x.min(), x.max()
    return out


def _stat_problems(
    entry: Any, actions: np.ndarray, commanded: np.ndarray, states: np.ndarray, episodes: int
) -> list[str]:
    """Differences between a statistics entry and the train data (``commanded  # (N, 7)``: the
    action dimensions each row's robot commands; only those enter the action statistics)."""
    out = []
    if not isinstance(entry, dict):
        return ["entry missing"]
    if entry.get("num_trajectories") != episodes:
        out.append(f"num_trajectories {entry.get('num_trajectories')}, train has {episodes}")
    if entry.get("num_transitions") != actions.shape[0]:
        out.append(f"num_transitions {entry.get('num_transitions')}, train has {actions.shape[0]}")
    everywhere = np.ones_like(states, dtype=bool)
    for key, data, rows in (("action", actions, commanded), ("state", states, everywhere)):
        feature = entry.get(key, {})
        mask = np.asarray(feature.get("mask", [True] * data.shape[1]), dtype=bool)
        expected = _masked_stats(data, rows)
        for stat, value in expected.items():
            stored = np.asarray(feature.get(stat, []), dtype=np.float64)
            check = mask & np.isfinite(value)
            if stored.shape != value.shape or not np.allclose(
                stored[check], value[check], atol=STAT_ATOL
            ):
                out.append(f"{key} {stat} differs from the train split")
    return out


@check("structure.statistics", "statistics", "splits", "action", "state")
def check_statistics(ctx: Context) -> list[Finding]:
    """``structure.statistics``: xembody_statistics.json matches the train episodes."""
    train = [ep for eps in ctx.episodes.values() for ep in eps if ep.split == "train"]
    if not train or ctx.data.split not in ("all", "train"):
        return []
    stats = ctx.data.statistics
    if not isinstance(stats, dict):
        return [
            Finding("structure.statistics", ALL, "warning", "xembody_statistics.json is missing")
        ]
    findings = []
    groups: dict[str, list[EpisodeData]] = defaultdict(list)
    for ep in train:
        groups[ep.embodiment].append(ep)
    usable = [ep for ep in train if ep.action is not None and ep.state is not None]
    if len(usable) != len(train):
        return []
    entries = dict(stats.get("embodiments", {}))
    for name, eps in [*sorted(groups.items()), (ALL, train)]:
        entry = stats.get("all") if name == ALL else entries.get(name)
        a = np.concatenate([np.asarray(ep.action, dtype=np.float64) for ep in eps])
        st = np.concatenate([np.asarray(ep.state, dtype=np.float64) for ep in eps])
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(st))):
            continue
        commanded = np.concatenate(
            [np.tile(ctx.action_mask(ep.embodiment), (ep.num_steps, 1)) for ep in eps]
        )
        problems = _stat_problems(entry, a, commanded, st, len(eps))
        if problems:
            summary = "xembody_statistics.json is stale: " + "; ".join(problems[:3])
            findings.append(Finding("structure.statistics", name, "error", summary, problems))
        else:
            summary = f"statistics match the {len(eps)} train episodes ({a.shape[0]} steps)"
            findings.append(Finding("structure.statistics", name, "info", summary, len(eps)))
    return findings


@check("structure.oxe_stats", "consumer_statistics", "splits", "action", "state")
def check_oxe_stats(ctx: Context) -> list[Finding]:
    """``structure.oxe_stats``: dataset_statistics.json in the Octo/OpenVLA layout and
    equal to a recomputation (numpy, as those consumers compute it) on the train episodes."""
    from xembody.rlds.statistics import consumer_layout_problems, consumer_statistics

    train = [ep for eps in ctx.episodes.values() for ep in eps if ep.split == "train"]
    if not train or ctx.data.split not in ("all", "train"):
        return []
    if any(ep.action is None or ep.state is None for ep in train):
        return []
    arrays = [np.asarray(a) for ep in train for a in (ep.action, ep.state)]
    if not all(np.all(np.isfinite(a)) for a in arrays):
        return []  # numbers.finite names the bad values; no statistics to recompute
    stats = ctx.data.consumer_statistics
    if stats is None:
        return [
            Finding(
                "structure.oxe_stats",
                ALL,
                "warning",
                "dataset_statistics.json is missing or not in the Octo/OpenVLA layout (a 1.0.0 "
                "build)",
            )
        ]
    problems = consumer_layout_problems(stats)
    if not problems:
        expected = consumer_statistics(
            (np.asarray(ep.action), np.asarray(ep.state)) for ep in train
        )
        for key in ("num_transitions", "num_trajectories"):
            if stats[key] != expected[key]:
                problems.append(f"{key} {stats[key]}, train has {expected[key]}")
        for key in ("action", "proprio"):
            for field, want in expected[key].items():
                if field == "mask":
                    continue
                if not np.allclose(stats[key][field], want, rtol=0, atol=STAT_ATOL):
                    problems.append(f"{key} {field} differs from the train split")
    if problems:
        return [
            Finding(
                "structure.oxe_stats",
                ALL,
                "error",
                "dataset_statistics.json: " + "; ".join(problems[:3]),
                problems,
            )
        ]
    return [
        Finding(
            "structure.oxe_stats",
            ALL,
            "info",
            f"Octo/OpenVLA layout; matches the {len(train)} train episodes",
            len(train),
        )
    ]


CHECKS = (check_statistics, check_oxe_stats)

__all__ = ["CHECKS", "STAT_ATOL", "check_oxe_stats", "check_statistics"]
