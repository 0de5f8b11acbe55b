"""``xembody validate``: structural, numeric, physical and cross-embodiment checks of ``xdemo``."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "validate",
        help="check a built xdemo config (structure, numbers, physics, cross-embodiment)",
        description="Read xdemo/<config> the way a consumer does (TFDS) and check it: features, "
        "flags, language; NaN, ranges, clipping, quaternions; joint limits, workspace, FK and "
        "action consistency, gripper sign, timing; action ranges, sign mirrors, TCP clusters and "
        "gripper gaps across robots. Exit status 1 when any check reports an error.",
    )
    parser.add_argument("name", help="dataset config, e.g. xdemo/all or xdemo/panda[:1.0.0]")
    parser.add_argument(
        "--data-dir", help="TFDS data dir (default: $TFDS_DATA_DIR or ~/tensorflow_datasets)"
    )
    parser.add_argument(
        "--split",
        default="all",
        help="all (train + val + test, default) or one of train, val, test (the views mini and "
        "test_<robot> are checked with all)",
    )
    parser.add_argument("--plots", metavar="DIR", help="write PNG histograms and TCP paths here")
    parser.add_argument("--json", metavar="FILE", help="write the JSON report here")
    parser.add_argument("--registry", help="user registry file (default: $XEMBODY_REGISTRY)")
    parser.add_argument(
        "--problems-only", action="store_true", help="table: show warnings and errors only"
    )
    parser.set_defaults(handler=_validate)


def _validate(args: argparse.Namespace) -> int:
    import os
    from pathlib import Path

    from xembody.rlds.validate.load import parse_name

    parse_name(args.name)  # fail on a malformed name before TensorFlow loads
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    from xembody.rlds.validate import validate_dataset

    report = validate_dataset(
        args.name,
        args.data_dir,
        args.split,
        registry=args.registry,
        plots_dir=args.plots,
    )
    print(report.table(verbose=not args.problems_only))
    if args.json:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(report.to_json(), encoding="utf-8")
        print(f"JSON report: {path}")
    for plot in report.plots:
        print(f"plot: {plot}")
    return 0 if report.ok else 1
