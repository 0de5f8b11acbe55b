"""Structure checks: features, splits, step flags, terminal flags, language, episode metadata.

Check ids: ``structure.features`` (keys, shapes, dtypes against :mod:`xembody.rlds.features`),
``structure.splits`` (an episode / session in one split only; only train / val / test are TFDS
splits, so ``split="all"`` holds each episode once; the views ``mini`` inside train and
``test_<robot>`` = that robot's test episodes), ``structure.flags`` (one ``is_first`` on step 0,
one ``is_last`` on the last step), ``structure.terminal`` (``is_terminal`` only on the last step,
equal to ``episode_metadata/terminated``), ``structure.language`` (an instruction on every step,
constant per episode, identical per task across robots), ``structure.metadata`` (registered
embodiment, DoF and joint mask, zero padding of joint_state / raw_action / object_state beyond
their real widths, discount, constant raw_action/object_state lengths)
and ``structure.images`` (shapes, blank cameras), ``structure.statistics``
(``xembody_statistics.json`` counts, mean, min and max against the train episodes) and
``structure.oxe_stats`` (``dataset_statistics.json`` exactly in the Octo/OpenVLA
layout, its numbers equal to a recomputation on the train episodes).
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from xembody.rlds.validate.context import Context
from xembody.rlds.validate.load import PRIMARY_SPLITS, EpisodeData
from xembody.rlds.validate.report import ALL, Finding


def _examples(items: list[str], limit: int = 2) -> str:
    shown = "; ".join(items[:limit])
    return shown + (f"; ... ({len(items) - limit} more)" if len(items) > limit else "")


def expected_features(ctx: Context) -> dict[str, tuple[tuple[int | None, ...], str]]:
    """The flat feature spec the dataset should have (joint width and image size as found)."""
    from xembody.rlds.features import CAMERAS, feature_spec, tfds_features
    from xembody.rlds.validate.load import flatten_tensor_info

    found = ctx.data.features
    joint = found.get("steps/observation/joint_state", ((1,), ""))[0]
    cameras = tuple(c for c in CAMERAS if f"steps/observation/{c}" in found)
    image = found.get(f"steps/observation/{cameras[0]}" if cameras else "", ((1, 1, 3), ""))[0]
    joint_dim = int(joint[0]) if joint and joint[0] else 1
    size = (int(image[0] or 1), int(image[1] or 1)) if len(image) == 3 else (1, 1)
    pooled = "steps/observation/joint_state_mask" in found or ctx.data.config == "all"
    layout = feature_spec(joint_dim, size, pooled=pooled, cameras=cameras)
    return flatten_tensor_info(tfds_features(layout).get_tensor_info())


def check_features(ctx: Context) -> list[Finding]:
    """``structure.features``: required keys present with the spec's shapes and dtypes."""
    expected = expected_features(ctx)
    found = ctx.data.features
    findings: list[Finding] = []
    missing = [k for k in expected if k not in found]
    wrong = [
        f"{k}: expected {expected[k][0]} {expected[k][1]}, found {found[k][0]} {found[k][1]}"
        for k in expected
        if k in found and found[k] != expected[k]
    ]
    extra = [k for k in found if k not in expected]
    if missing:
        findings.append(
            Finding(
                "structure.features",
                ALL,
                "error",
                f"missing features: {', '.join(missing)}",
                missing,
            )
        )
    if wrong:
        findings.append(Finding("structure.features", ALL, "error", _examples(wrong, 4), wrong))
    joint = found.get("steps/observation/joint_state")
    if joint is not None and joint[0]:
        width = int(joint[0][0] or 0)
        dofs = {n: c.dof for n, c in ctx.configs.items() if n in ctx.episodes}
        narrow = [f"{n} ({d} DoF)" for n, d in dofs.items() if d > width]
        if narrow:
            findings.append(
                Finding(
                    "structure.features",
                    ALL,
                    "error",
                    f"observation/joint_state has {width} columns, fewer than the DoF of "
                    f"{', '.join(narrow)}",
                    width,
                )
            )
        elif (
            ctx.data.config != "all" and ctx.data.config in dofs and dofs[ctx.data.config] != width
        ):
            findings.append(
                Finding(
                    "structure.features",
                    ALL,
                    "error",
                    f"observation/joint_state has {width} columns; xdemo/{ctx.data.config} "
                    f"has {dofs[ctx.data.config]} DoF",
                    width,
                )
            )
    if not findings:
        note = f"; extra: {', '.join(extra)}" if extra else ""
        findings.append(
            Finding(
                "structure.features",
                ALL,
                "info",
                f"{len(expected)} features with the expected shapes and dtypes{note}",
                len(expected),
            )
        )
    return findings


def check_splits(ctx: Context) -> list[Finding]:
    """``structure.splits``: no episode or session in two splits; subset splits consistent."""
    ids = ctx.data.split_ids
    problems: list[str] = []
    owner: dict[str, str] = {}
    session_owner: dict[str, set[str]] = defaultdict(set)
    for split in PRIMARY_SPLITS:
        for eid in ids.get(split, ()):
            if eid in owner:
                problems.append(f"episode {eid} in both {owner[eid]} and {split}")
            owner.setdefault(eid, split)
            session_owner[eid.rsplit("/", 1)[0]].add(split)
        dup = len(ids.get(split, ())) - len(set(ids.get(split, ())))
        if dup:
            problems.append(f"{split}: {dup} duplicated episode id(s)")
    copies = [s for s in ctx.data.declared_splits if s not in PRIMARY_SPLITS]
    if copies:
        problems.append(
            f"TFDS splits {', '.join(copies)} besides train/val/test: split='all' (what Octo and "
            "OpenVLA read for statistics) counts their episodes twice; make them views"
        )
    for session, splits in sorted(session_owner.items()):
        if len(splits) > 1:
            problems.append(f"session {session} split across {', '.join(sorted(splits))}")
    if "mini" in ids:
        outside = sorted(set(ids["mini"]) - set(ids.get("train", ())))
        if outside:
            problems.append(f"mini: {len(outside)} episode(s) not in train, e.g. {outside[0]}")
    test = set(ids.get("test", ()))
    for split, members in ids.items():
        if split.startswith("test_"):
            robot = split[len("test_") :]
            want = {e for e in test if e.split("/", 1)[0] == robot}
            if set(members) != want:
                problems.append(
                    f"{split}: {len(members)} episode(s), expected the {len(want)} test episodes "
                    f"of {robot}"
                )
    if problems:
        return [Finding("structure.splits", ALL, "error", _examples(problems, 3), problems)]
    sizes = ", ".join(f"{k} {len(v)}" for k, v in ids.items())
    return [
        Finding(
            "structure.splits",
            ALL,
            "info",
            f"splits by session; {sizes}",
            dict((k, len(v)) for k, v in ids.items()),
        )
    ]


def _flag_problems(ep: EpisodeData) -> list[str]:
    out = []
    T = ep.num_steps
    for name, arr, want in (("is_first", ep.is_first, 0), ("is_last", ep.is_last, T - 1)):
        if arr is None:
            continue
        where = np.flatnonzero(arr)
        if len(where) == 0:
            out.append(f"{ep.episode_id}: no {name} (expected on step {want})")
        elif len(where) > 1:
            out.append(f"{ep.episode_id}: {name} on {len(where)} steps {where[:4].tolist()}")
        elif where[0] != want:
            out.append(f"{ep.episode_id}: {name} on step {int(where[0])}, expected {want}")
    return out


def check_flags(ctx: Context) -> list[Finding]:
    """``structure.flags``: exactly one ``is_first`` (step 0) and one ``is_last`` (last step)."""
    findings = []
    for name, episodes in ctx.episodes.items():
        problems = [p for ep in episodes for p in _flag_problems(ep)]
        bad = sum(bool(_flag_problems(ep)) for ep in episodes)
        if problems:
            findings.append(
                Finding(
                    "structure.flags",
                    name,
                    "error",
                    f"{bad}/{len(episodes)} episode(s) with wrong is_first/is_last: "
                    + _examples(problems),
                    bad,
                )
            )
        else:
            findings.append(
                Finding(
                    "structure.flags",
                    name,
                    "info",
                    f"{len(episodes)} episodes: one is_first on step 0, one is_last on the "
                    "last step",
                    0,
                )
            )
    return findings


def check_terminal(ctx: Context) -> list[Finding]:
    """``structure.terminal``: only on the last step, and exactly when ``terminated``."""
    findings = []
    for name, episodes in ctx.episodes.items():
        problems = []
        late: list[str] = []
        n_term = 0
        for ep in episodes:
            if ep.is_terminal is None or ep.num_steps == 0:
                continue
            terminated = bool(ep.metadata.get("terminated", False))
            success = bool(ep.metadata.get("success", False))
            n_term += terminated
            early = np.flatnonzero(ep.is_terminal[:-1])
            if len(early):
                problems.append(f"{ep.episode_id}: is_terminal on step {int(early[0])} (not last)")
            if bool(ep.is_terminal[-1]) != terminated:
                problems.append(
                    f"{ep.episode_id}: last is_terminal={bool(ep.is_terminal[-1])} but "
                    f"terminated={terminated}"
                )
            if success and not terminated:
                late.append(ep.episode_id)
        if late:
            findings.append(
                Finding(
                    "structure.terminal",
                    name,
                    "warning",
                    f"{len(late)} successful episode(s) ended by the time limit (terminated=False), "
                    f"e.g. {late[0]}",
                    len(late),
                )
            )
        if problems:
            findings.append(
                Finding("structure.terminal", name, "error", _examples(problems), len(problems))
            )
        elif not late:
            findings.append(
                Finding(
                    "structure.terminal",
                    name,
                    "info",
                    f"{n_term} terminated (success/failure), {len(episodes) - n_term} by time "
                    "limit; is_terminal matches",
                    n_term,
                )
            )
    return findings


def check_language(ctx: Context) -> list[Finding]:
    """``structure.language``: present and constant per episode, one instruction per task."""
    findings = []
    per_task: dict[str, dict[str, set[str]]] = defaultdict(lambda: defaultdict(set))
    for name, episodes in ctx.episodes.items():
        problems = []
        for ep in episodes:
            if ep.language is None:
                continue
            texts = {str(t) for t in ep.language}
            empty = [i for i, t in enumerate(ep.language) if not str(t).strip()]
            if empty:
                problems.append(f"{ep.episode_id}: empty instruction on {len(empty)} step(s)")
            if len(texts) > 1:
                problems.append(f"{ep.episode_id}: {len(texts)} different instructions")
            per_task[ep.task][name].update(t for t in texts if t.strip())
        if problems:
            findings.append(
                Finding("structure.language", name, "error", _examples(problems), len(problems))
            )
        else:
            findings.append(
                Finding(
                    "structure.language",
                    name,
                    "info",
                    "an instruction on every step, constant per episode",
                    0,
                )
            )
    for task, robots in sorted(per_task.items()):
        distinct = sorted({t for ts in robots.values() for t in ts})
        if len(distinct) > 1:
            detail = "; ".join(f"{r}: {sorted(ts)}" for r, ts in sorted(robots.items()))
            findings.append(
                Finding(
                    "structure.language",
                    ALL,
                    "error",
                    f"task {task!r} has {len(distinct)} instructions across robots ({detail})",
                    distinct,
                )
            )
        elif distinct:
            findings.append(
                Finding(
                    "structure.language",
                    ALL,
                    "info",
                    f"task {task!r}: {distinct[0]!r} on {len(robots)} robot(s)",
                    distinct,
                )
            )
    return findings


def check_metadata(ctx: Context) -> list[Finding]:
    """``structure.metadata``: embodiment registered, DoF, joint mask/padding, discount, lengths."""
    findings = []
    for name, episodes in ctx.episodes.items():
        config = ctx.configs.get(name)
        problems: list[str] = []
        warnings: list[str] = []
        if config is None:
            findings.append(
                Finding(
                    "structure.metadata",
                    name,
                    "error",
                    f"embodiment {name!r} is not in the registry: physics checks skipped "
                    "(pass --registry)",
                    None,
                )
            )
            continue
        for ep in episodes:
            dof = ep.metadata.get("dof")
            if dof is not None and int(dof) != config.dof:
                problems.append(f"{ep.episode_id}: dof {dof}, registry {config.dof}")
            if ep.joint_state is not None and ep.joint_state.shape[1] > config.dof:
                pad = ep.joint_state[:, config.dof :]
                if np.any(pad != 0):
                    problems.append(f"{ep.episode_id}: joint_state padding is not zero")
            if ep.joint_state_mask is not None:
                want = np.arange(ep.joint_state_mask.shape[1]) < config.dof
                if not np.all(ep.joint_state_mask == want[None]):
                    problems.append(
                        f"{ep.episode_id}: joint_state_mask is not {config.dof} x true then false"
                    )
            mask = ep.metadata.get("action_mask")
            if mask is not None and tuple(bool(m) for m in np.ravel(mask)) != config.action_mask:
                problems.append(
                    f"{ep.episode_id}: action_mask {np.ravel(mask).astype(int).tolist()}, registry "
                    f"{[int(m) for m in config.action_mask]}"
                )
            if ep.discount is not None and np.any(ep.discount != 1.0):
                warnings.append(
                    f"{ep.episode_id}: discount != 1 on {int(np.sum(ep.discount != 1.0))} step(s)"
                )
            for key in ("raw_action_len", "object_state_len"):
                lengths = ep.steps.get(key)
                if lengths is not None and len(np.unique(lengths)) > 1:
                    problems.append(
                        f"{ep.episode_id}: {key[:-4]} length varies within the episode "
                        f"{sorted(set(lengths.tolist()))[:4]}"
                    )
            for key in ("raw_action", "object_state"):
                used, width = ep.steps.get(f"{key}_used"), ep.metadata.get(f"{key}_dim")
                if used is not None and width is not None and int(np.max(used)) > int(width):
                    step = int(np.argmax(np.asarray(used) > int(width)))
                    problems.append(
                        f"{ep.where(step)}: {key} column {int(np.max(used)) - 1} is not zero, "
                        f"beyond the episode's {key}_dim = {int(width)} (padding must be zero)"
                    )
        if problems:
            findings.append(
                Finding("structure.metadata", name, "error", _examples(problems), len(problems))
            )
        if warnings:
            findings.append(
                Finding("structure.metadata", name, "warning", _examples(warnings), len(warnings))
            )
        if not problems and not warnings:
            findings.append(
                Finding(
                    "structure.metadata",
                    name,
                    "info",
                    f"registered, {config.dof} DoF, joint mask/padding, discount and lengths "
                    "consistent",
                    config.dof,
                )
            )
    return findings


def check_images(ctx: Context) -> list[Finding]:
    """``structure.images``: decoded shapes match the features; blank cameras as declared."""
    findings = []
    shapes = {
        cam: ctx.data.features.get(f"steps/observation/{cam}", ((), ""))[0]
        for cam in ("image", "wrist_image")
    }
    for name, episodes in ctx.episodes.items():
        problems: list[str] = []
        warnings: list[str] = []
        for ep in episodes:
            for cam, flag in (("image", "has_image"), ("wrist_image", "has_wrist_image")):
                shape = ep.steps.get(f"{cam}_shape")
                peak = ep.steps.get(f"{cam}_max")
                if shape is None or peak is None or len(shape) == 0:
                    continue
                want = np.array([s if s is not None else -1 for s in shapes[cam]])
                if want.size == 3 and np.any((shape != want[None]) & (want[None] >= 0)):
                    problems.append(f"{ep.episode_id}: {cam} decodes to {shape[0].tolist()}")
                declared = ep.metadata.get(flag)
                if declared is False and np.any(peak > 0):
                    problems.append(f"{ep.episode_id}: {flag}=False but {cam} is not all zeros")
                if declared is True and np.all(peak == 0):
                    warnings.append(f"{ep.episode_id}: {flag}=True but {cam} is all zeros")
                mean = ep.steps.get(f"{cam}_mean")
                if declared and mean is not None and len(mean) > 2 and np.ptp(mean) == 0:
                    warnings.append(f"{ep.episode_id}: {cam} never changes over the episode")
        if problems:
            findings.append(
                Finding("structure.images", name, "error", _examples(problems), len(problems))
            )
        if warnings:
            findings.append(
                Finding("structure.images", name, "warning", _examples(warnings), len(warnings))
            )
        if not problems and not warnings:
            wrist = [ep.metadata.get("has_wrist_image") for ep in episodes]
            findings.append(
                Finding(
                    "structure.images",
                    name,
                    "info",
                    f"{shapes['image']} images decode; wrist camera "
                    f"{'present' if all(wrist) else 'absent (zeros)' if not any(wrist) else 'mixed'}",
                    None,
                )
            )
    return findings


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
            findings.append(
                Finding(
                    "structure.statistics",
                    name,
                    "error",
                    "xembody_statistics.json is stale: " + "; ".join(problems[:3]),
                    problems,
                )
            )
        else:
            findings.append(
                Finding(
                    "structure.statistics",
                    name,
                    "info",
                    f"statistics match the {len(eps)} train episodes ({a.shape[0]} steps)",
                    len(eps),
                )
            )
    return findings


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


CHECKS = (
    check_features,
    check_statistics,
    check_oxe_stats,
    check_splits,
    check_flags,
    check_terminal,
    check_language,
    check_metadata,
    check_images,
)

__all__ = [
    "CHECKS",
    "check_features",
    "check_flags",
    "check_images",
    "check_language",
    "check_metadata",
    "check_oxe_stats",
    "check_splits",
    "check_statistics",
    "check_terminal",
    "expected_features",
]
