"""Episode structure checks: readable, step flags, terminal flags, language, metadata, images.

Check ids: ``structure.readable`` (every episode of the source could be read), ``structure.flags`` (one ``is_first`` on step 0,
one ``is_last`` on the last step), ``structure.terminal`` (``is_terminal`` only on the last step,
equal to ``episode_metadata/terminated``), ``structure.language`` (an instruction on every step,
constant per episode, identical per task across robots), ``structure.metadata`` (registered
embodiment, DoF and joint mask, zero padding of joint_state / raw_action / object_state beyond
their real widths, discount, constant raw_action/object_state lengths)
and ``structure.images`` (shapes, blank cameras). The dataset-level layout (features,
splits) is checked in :mod:`xembody.validate.layout`, the statistics files in
:mod:`xembody.validate.statistics`.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from xembody.validate.context import Context, has_joint_state
from xembody.validate.episodes import EpisodeData
from xembody.validate.report import ALL, Finding, Severity, check, examples, outcome


@check("structure.readable")
def check_readable(ctx: Context) -> list[Finding]:
    """``structure.readable``: every episode of the source could be read."""
    bad = list(ctx.data.unreadable)
    if bad:
        return [
            Finding(
                "structure.readable",
                ALL,
                "error",
                f"{len(bad)} episode(s) could not be read: " + examples(bad),
                bad,
            )
        ]
    n = len(ctx.data.episodes)
    return [Finding("structure.readable", ALL, "info", f"all {n} episodes read", n)]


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


@check("structure.flags", "step_flags")
def check_flags(ctx: Context) -> list[Finding]:
    """``structure.flags``: exactly one ``is_first`` (step 0) and one ``is_last`` (last step)."""
    findings = []
    for name, episodes in ctx.episodes.items():
        problems = [p for ep in episodes for p in _flag_problems(ep)]
        bad = sum(bool(_flag_problems(ep)) for ep in episodes)
        if problems:
            summary = f"{bad}/{len(episodes)} episode(s) with wrong is_first/is_last: " + examples(
                problems
            )
            findings.append(Finding("structure.flags", name, "error", summary, bad))
        else:
            summary = (
                f"{len(episodes)} episodes: one is_first on step 0, one is_last on the last step"
            )
            findings.append(Finding("structure.flags", name, "info", summary, 0))
    return findings


@check("structure.terminal", "terminal")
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
            summary = (
                f"{len(late)} successful episode(s) ended by the time limit (terminated=False), "
                f"e.g. {late[0]}"
            )
            findings.append(Finding("structure.terminal", name, "warning", summary, len(late)))
        if problems:
            findings.append(
                Finding("structure.terminal", name, "error", examples(problems), len(problems))
            )
        elif not late:
            summary = (
                f"{n_term} terminated (success/failure), {len(episodes) - n_term} by time "
                "limit; is_terminal matches"
            )
            findings.append(Finding("structure.terminal", name, "info", summary, n_term))
    return findings


@check("structure.language", "language")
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
        ok = "an instruction on every step, constant per episode"
        findings += outcome("structure.language", name, ok, errors=problems, value=0)
    for task, robots in sorted(per_task.items()):
        distinct = sorted({t for ts in robots.values() for t in ts})
        if not distinct:
            continue
        many = len(distinct) > 1
        detail = "; ".join(f"{r}: {sorted(ts)}" for r, ts in sorted(robots.items()))
        summary = (
            f"task {task!r} has {len(distinct)} instructions across robots ({detail})"
            if many
            else f"task {task!r}: {distinct[0]!r} on {len(robots)} robot(s)"
        )
        severity: Severity = "error" if many else "info"
        findings.append(Finding("structure.language", ALL, severity, summary, distinct))
    return findings


@check("structure.metadata", "episode_metadata")
def check_metadata(ctx: Context) -> list[Finding]:
    """``structure.metadata``: embodiment registered, DoF, joint mask/padding, discount, lengths."""
    findings = []
    for name, episodes in ctx.episodes.items():
        config = ctx.configs.get(name)
        problems: list[str] = []
        warnings: list[str] = []
        if config is None:
            summary = (
                f"embodiment {name!r} is not in the registry: physics checks skipped "
                "(pass --registry)"
            )
            findings.append(Finding("structure.metadata", name, "error", summary, None))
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
                joints = has_joint_state(ep)
                want = (np.arange(ep.joint_state_mask.shape[1]) < config.dof) & joints
                if not np.all(ep.joint_state_mask == want[None]):
                    expected = f"{config.dof} x true then false" if joints else "all false"
                    problems.append(f"{ep.episode_id}: joint_state_mask is not {expected}")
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
        ok = f"registered, {config.dof} DoF, joint mask/padding, discount and lengths consistent"
        findings += outcome(
            "structure.metadata", name, ok, errors=problems, warnings=warnings, value=config.dof
        )
    return findings


@check("structure.images", "images")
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
        wrist = [ep.metadata.get("has_wrist_image") for ep in episodes]
        ok = (
            f"{shapes['image']} images decode; wrist camera "
            f"{'present' if all(wrist) else 'absent (zeros)' if not any(wrist) else 'mixed'}"
        )
        findings += outcome("structure.images", name, ok, errors=problems, warnings=warnings)
    return findings


CHECKS = (
    check_readable,
    check_flags,
    check_terminal,
    check_language,
    check_metadata,
    check_images,
)

__all__ = [
    "CHECKS",
    "check_flags",
    "check_images",
    "check_language",
    "check_metadata",
    "check_readable",
    "check_terminal",
]
