"""Run every check on what one reader delivers and collect a report.

``validate(reader)`` is the one runner; :func:`validate_dataset` (a built ``xdemo`` config, read
through TFDS), :func:`validate_lerobot` (a ``xembody export lerobot`` directory) and
:func:`validate_raw` (the HDF5 recordings of ``xembody collect``) pick the reader. A check that
needs data the source lacks (:func:`xembody.validate.report.check`) is not run: it is reported
once as ``n/a`` with what is missing.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from xembody.validate.context import Context, make_context
from xembody.validate.episodes import PROVIDES, EpisodeReader, LoadedDataset
from xembody.validate.report import (
    ALL,
    Finding,
    ValidationReport,
    check_id_of,
    needs_of,
    sort_findings,
)

Check = Callable[[Context], list[Finding]]


def all_checks() -> tuple[Check, ...]:
    """Every check in report order: structure, statistics, numbers, physics, cross-embodiment."""
    from xembody.validate import (
        cross,
        gripper_timing,
        layout,
        numeric,
        physics,
        statistics,
        structure,
    )

    return (
        layout.check_features,
        *statistics.CHECKS,
        layout.check_splits,
        *structure.CHECKS,
        *numeric.CHECKS,
        *physics.CHECKS,
        *gripper_timing.CHECKS,
        *cross.CHECKS,
    )


def check_ids() -> tuple[str, ...]:
    """Check ids in report order (``structure.flags``, ...)."""
    return tuple(check_id_of(fn) for fn in all_checks())


def _not_applicable(fn: Check, data: LoadedDataset) -> Finding | None:
    missing = sorted(needs_of(fn) - data.provides)
    if not missing:
        return None
    what = "; ".join(PROVIDES.get(m, m) for m in missing)
    return Finding(
        check_id_of(fn),
        ALL,
        "n/a",
        f"not applicable: a {data.source} source has no {what}",
        missing,
    )


def validate(
    reader: EpisodeReader,
    *,
    registry: str | os.PathLike[str] | None = None,
    plots_dir: str | os.PathLike[str] | None = None,
    checks: Sequence[Check] | None = None,
    progress: bool = False,
) -> ValidationReport:
    """Read ``reader``'s source and run ``checks`` (default: all) on it.

    Robot configs come from :func:`xembody.robots.load_registry` (``registry``: a user registry
    file beside the built-ins). ``plots_dir``: also write PNG histograms and TCP trajectories.
    ``progress``: show the reading and the checks (:mod:`xembody._progress`).
    """
    from xembody._progress import tracked
    from xembody.robots.registry import load_registry

    data = reader.read(progress=progress)
    reg = load_registry(registry)
    names = {ep.embodiment for ep in data.episodes}
    configs = {n: reg[n] for n in names if n in reg}
    ctx = make_context(data, configs)
    findings: list[Finding] = []
    if not data.episodes:
        findings.append(Finding("structure.features", ALL, "error", f"{data.name}: no episodes"))
    chosen = tuple(checks) if checks is not None else all_checks()
    for fn in tracked(chosen, len(chosen), "validate: checking", "check", enabled=progress):
        skipped = _not_applicable(fn, data)
        findings.extend([skipped] if skipped is not None else fn(ctx))
    tasks = {ep.task for ep in data.episodes}
    robots_per_task = {t: {ep.embodiment for ep in data.episodes if ep.task == t} for t in tasks}
    if tasks and all(len(r) < 2 for r in robots_per_task.values()):
        findings.append(
            Finding(
                "cross.action_range",
                ALL,
                "info",
                f"no task ({', '.join(sorted(tasks))}) has two or more robots: the "
                "cross-embodiment distribution checks do not apply",
            )
        )
    plots: tuple[str, ...] = ()
    if plots_dir is not None and data.episodes:
        from xembody.validate.plots import write_plots

        plots = tuple(str(p) for p in write_plots(ctx, Path(plots_dir)))
    return ValidationReport(
        dataset=data.name,
        version_dir=str(data.version_dir),
        split=data.split,
        findings=sort_findings(findings, check_ids()),
        episodes={k: len(v) for k, v in ctx.episodes.items()},
        steps={k: sum(ep.num_steps for ep in v) for k, v in ctx.episodes.items()},
        plots=plots,
        source=data.source,
    )


def validate_dataset(
    name: str,
    data_dir: str | os.PathLike[str] | None = None,
    split: str = "all",
    **options: Any,
) -> ValidationReport:
    """Validate ``name`` (``xdemo/<config>[:<version>]``) in ``data_dir`` (default
    ``$TFDS_DATA_DIR``), read as a consumer reads it; ``split``: ``all`` (train + val + test) or
    one split name. ``options``: those of :func:`validate`."""
    from xembody.validate.readers.tfds import TfdsReader

    return validate(TfdsReader(name, data_dir, split), **options)


def validate_lerobot(root: str | os.PathLike[str], **options: Any) -> ValidationReport:
    """Validate the LeRobot v3.0 directory ``root`` written by ``xembody export lerobot``."""
    from xembody.validate.readers.lerobot import LeRobotReader

    return validate(LeRobotReader(Path(root)), **options)


def validate_raw(raw_dir: str | os.PathLike[str], **options: Any) -> ValidationReport:
    """Validate the native HDF5 recordings under ``raw_dir`` (``xembody collect --out``); the
    robot configs come from ``options["registry"]`` as in :func:`validate`."""
    from xembody.validate.readers.raw import RawReader

    return validate(RawReader(Path(raw_dir), registry=options.get("registry")), **options)


__all__ = [
    "Check",
    "all_checks",
    "check_ids",
    "validate",
    "validate_dataset",
    "validate_lerobot",
    "validate_raw",
]
