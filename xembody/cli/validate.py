"""``xembody validate``: the same checks on a built xdemo config, a LeRobot export or raw recordings."""

from __future__ import annotations

import argparse
from typing import Any

from xembody.cli._common import (
    add_command,
    add_data_dir,
    add_no_progress,
    add_registry,
    write_text_report,
)


def register(subparsers: Any) -> None:
    parser = add_command(
        subparsers,
        "validate",
        "check a built xdemo config, a LeRobot export or raw recordings",
        """Read xdemo/<config> the way a consumer does (TFDS), a LeRobot export (--lerobot DIR,
        written by 'xembody export lerobot') or raw recordings (--raw DIR, written by 'xembody
        collect') and run the same checks on it: features, flags, language; NaN, ranges,
        clipping, quaternions; joint limits, workspace, FK and action consistency, gripper sign,
        timing; action ranges, sign mirrors, TCP clusters and gripper gaps across robots. A check
        that needs data the source lacks is reported as n/a. Exit status 1 when any check reports
        an error.""",
    )
    parser.add_argument(
        "name", nargs="?", help="dataset config, e.g. xdemo/all or xdemo/panda[:2.0.0]"
    )
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--lerobot", metavar="DIR", help="validate a LeRobot export instead")
    source.add_argument("--raw", metavar="DIR", help="validate raw HDF5 recordings instead")
    add_data_dir(parser)
    parser.add_argument(
        "--split",
        default="all",
        help="all (train + val + test, default) or one of train, val, test (the views mini and "
        "test_<robot> are checked with all)",
    )
    parser.add_argument("--plots", metavar="DIR", help="write PNG histograms and TCP paths here")
    parser.add_argument("--json", metavar="FILE", help="write the JSON report here")
    add_registry(parser)
    parser.add_argument(
        "--problems-only", action="store_true", help="table: show warnings and errors only"
    )
    add_no_progress(parser)
    parser.set_defaults(handler=_validate)


def _validate(args: argparse.Namespace) -> int:
    import os

    from xembody.errors import UsageError

    given = [flag for flag, value in (("NAME", args.name), ("--lerobot", args.lerobot),
                                      ("--raw", args.raw)) if value]  # fmt: skip
    if len(given) != 1:
        raise UsageError(
            "validate: expected exactly one of NAME (xdemo/<config>), --lerobot DIR or --raw "
            f"DIR, found {' and '.join(given) or 'none'}"
        )
    if (args.lerobot or args.raw) and (args.data_dir or args.split != "all"):
        raise UsageError("--data-dir / --split: only used with a dataset NAME")
    from xembody.rlds.locate import parse_name

    if args.name:
        parse_name(args.name)  # fail on a malformed name before TensorFlow loads
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    from xembody.validate import validate_dataset, validate_lerobot, validate_raw

    options: dict[str, Any] = {
        "registry": args.registry,
        "plots_dir": args.plots,
        "progress": not args.no_progress,
    }
    if args.lerobot:
        report = validate_lerobot(args.lerobot, **options)
    elif args.raw:
        report = validate_raw(args.raw, **options)
    else:
        report = validate_dataset(args.name, args.data_dir, args.split, **options)
    print(report.table(verbose=not args.problems_only))
    if args.json:
        print(f"JSON report: {write_text_report(args.json, report.to_json())}")
    for plot in report.plots:
        print(f"plot: {plot}")
    return 0 if report.ok else 1
