"""``xembody results``: record a finished experiment, render the docs' results from the records."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from xembody.cli._common import add_command, add_group, picked


def register(subparsers: Any) -> None:
    sub = add_group(
        subparsers, "results", "record an experiment; render docs/results.md from the records"
    )
    p = add_command(
        sub,
        "record",
        "record a finished run as results/<name>.record.json",
        """Record a finished run: its output JSON (--from: a diagnose.json, a bench JSON, or any
        JSON object with columns and rows), the exact command (--command, once per line), the git
        revision it ran at (default: HEAD of --repo, flagged dirty when tracked files differ),
        this machine (CPU, cores, memory, GPU, load) and the output's date, written atomically
        to <results>/<name>.record.json.""",
    )
    p.add_argument("name", help="record name: lowercase words joined by '-', e.g. lift-3arm")
    p.add_argument("--from", dest="source", required=True, help="the run's output JSON")
    p.add_argument(
        "--command",
        action="append",
        required=True,
        help="the exact command that produced it; repeat for a pipeline (one line each)",
    )
    p.add_argument("--title", default="", help="one line: what the experiment is")
    p.add_argument("--kind", help="how it is rendered (default: detected from the JSON)")
    p.add_argument("--revision", help="the commit it ran at (default: HEAD of --repo)")
    p.add_argument("--repo", default=".", help="the git checkout it ran in (default: .)")
    p.add_argument("--machine-note", default="", help="e.g. 'shared with 8 jobs'")
    load = p.add_mutually_exclusive_group()
    load.add_argument(
        "--under-load",
        dest="under_load",
        action="store_true",
        default=None,
        help="the machine was shared while it ran (default: from the load average now)",
    )
    load.add_argument(
        "--quiet-machine", dest="under_load", action="store_false", help="nothing else ran"
    )
    p.add_argument("--wall-s", type=float, help="the command's wall time in seconds")
    p.add_argument("--notes", default="", help="a short paragraph shown with the record")
    p.add_argument("--results", default="results", help="records directory (default: results)")
    p.add_argument("--overwrite", action="store_true", help="replace a record of that name")
    p.set_defaults(handler=_record)

    r = add_command(
        sub,
        "render",
        "render docs/results.md and the embedded results tables",
        """Render docs/results.md from results/*.record.json, and every <!-- results NAME VIEW
        --> block of README.md and docs/*.md from its record. --check writes nothing and exits 1
        if a page differs from its rendering or a results number the docs cite is in no
        record.""",
    )
    r.add_argument("--root", default=".", help="repository root (default: .)")
    r.add_argument("--check", action="store_true", help="only check; exit 1 on any difference")
    r.set_defaults(handler=_render)


def _record(args: argparse.Namespace) -> int:
    from xembody.results.record import make_record, write_record

    record = make_record(
        args.name,
        **picked(args, "source", "title", "kind", "revision", "repo", "machine_note",
                 "under_load", "wall_s", "notes", command="\n".join(args.command)),
    )  # fmt: skip
    path = write_record(record, args.results, overwrite=args.overwrite)
    dirty = " (tracked files differed from it: dirty)" if record.revision_dirty else ""
    print(f"wrote {path}: {record.kind}, revision {record.revision[:7]}{dirty}")
    print("next: xembody results render")
    return 0


def _render(args: argparse.Namespace) -> int:
    from xembody.results.citations import check_citations
    from xembody.results.render import stale_pages, write_pages

    root = Path(args.root)
    if args.check:
        stale = stale_pages(root)
        problems = check_citations(root)
        for page in stale:
            print(f"{page}: differs from its rendering (run: xembody results render)")
        for problem in problems:
            print(problem)
        return 1 if stale or problems else 0
    for page in write_pages(root):
        print(f"wrote {page}")
    problems = check_citations(root)
    for problem in problems:
        print(problem)
    return 1 if problems else 0
