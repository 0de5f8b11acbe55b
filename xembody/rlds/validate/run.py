"""``validate_dataset``: load a config as a consumer does, run every check, collect a report."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

from xembody.rlds.validate.context import Context, make_context
from xembody.rlds.validate.report import Finding, ValidationReport, sort_findings

Check = Callable[[Context], list[Finding]]


def all_checks() -> tuple[Check, ...]:
    """Every check in report order: structure, numbers, physics, cross-embodiment."""
    from xembody.rlds.validate import cross, numeric, physics, structure

    return (*structure.CHECKS, *numeric.CHECKS, *physics.CHECKS, *cross.CHECKS)


def check_ids() -> tuple[str, ...]:
    """Check ids in report order (``structure.flags``, ...)."""
    ids = []
    for fn in all_checks():
        module = fn.__module__.rsplit(".", 1)[-1]
        prefix = {"numeric": "numbers"}.get(module, module)
        ids.append(f"{prefix}.{fn.__name__.removeprefix('check_')}")
    return tuple(ids)


def validate_dataset(
    name: str,
    data_dir: str | os.PathLike[str] | None = None,
    split: str = "all",
    *,
    registry: str | os.PathLike[str] | None = None,
    plots_dir: str | os.PathLike[str] | None = None,
    checks: Sequence[Check] | None = None,
) -> ValidationReport:
    """Validate ``name`` (``xdemo/<config>``) in ``data_dir`` (default ``$TFDS_DATA_DIR``).

    ``split``: ``all`` (train + val + test) or one split name. Robot configs come from
    :func:`xembody.robots.load_registry` (``registry``: a user registry file beside the
    built-ins). ``plots_dir``: also write PNG histograms and TCP trajectories there.
    """
    from xembody.rlds.validate.load import load_dataset
    from xembody.robots.registry import load_registry

    data = load_dataset(name, data_dir, split)
    reg = load_registry(registry)
    names = {ep.embodiment for ep in data.episodes}
    configs = {n: reg[n] for n in names if n in reg}
    ctx = make_context(data, configs)
    findings: list[Finding] = []
    if not data.episodes:
        findings.append(Finding("structure.features", "all", "error", f"{name}: no episodes"))
    for check in checks if checks is not None else all_checks():
        findings.extend(check(ctx))
    tasks = {ep.task for ep in data.episodes}
    robots_per_task = {t: {ep.embodiment for ep in data.episodes if ep.task == t} for t in tasks}
    if tasks and all(len(r) < 2 for r in robots_per_task.values()):
        findings.append(
            Finding(
                "cross.action_range",
                "all",
                "info",
                f"no task ({', '.join(sorted(tasks))}) has two or more robots: the "
                "cross-embodiment distribution checks do not apply",
            )
        )
    plots: tuple[str, ...] = ()
    if plots_dir is not None and data.episodes:
        from xembody.rlds.validate.plots import write_plots

        plots = tuple(str(p) for p in write_plots(ctx, Path(plots_dir)))
    return ValidationReport(
        dataset=name,
        version_dir=str(data.version_dir),
        split=split,
        findings=sort_findings(findings, check_ids()),
        episodes={k: len(v) for k, v in ctx.episodes.items()},
        steps={k: sum(ep.num_steps for ep in v) for k, v in ctx.episodes.items()},
        plots=plots,
    )


__all__ = ["all_checks", "check_ids", "validate_dataset"]
