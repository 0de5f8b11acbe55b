"""``xembody build``: native recordings -> the TFDS dataset ``xdemo`` (per embodiment + ``all``)."""

from __future__ import annotations

import argparse
from typing import Any

from xembody.cli._common import (
    add_command,
    add_data_dir,
    add_no_progress,
    add_on_bad_recording,
    add_registry,
    picked,
)


def register(subparsers: Any) -> None:
    parser = add_command(
        subparsers,
        "build",
        "build the TFDS dataset xdemo from native recordings",
        """Build xdemo/<config> from <raw>/<robot>/<task>/session_<k>.h5 into a TFDS data dir. The
        previous version stays loadable until the new one is complete.""",
    )
    parser.add_argument("--raw", required=True, help="directory of native recordings")
    add_data_dir(parser)
    parser.add_argument(
        "--configs", default="all", help="comma-separated configs: all and/or embodiment names"
    )
    parser.add_argument(
        "--image-size",
        type=int,
        help="resize images to N x N pixels (recordings without cameras give a dataset without "
        "image features)",
    )
    parser.add_argument("--beam", action="store_true", help="run through Apache Beam")
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        help="processes for reading recordings and making examples (with --beam: DirectRunner "
        "workers, multi-processing when > 1)",
    )
    parser.add_argument(
        "--beam-options",
        help="extra Beam pipeline flags passed through, space-separated, leading -- optional: "
        '--beam-options "runner=FlinkRunner flink_master=host:8081" (default runner: the local '
        "DirectRunner)",
    )
    parser.add_argument(
        "--verbose", action="store_true", help="keep TFDS's own messages and progress bars"
    )
    add_registry(parser)
    add_no_progress(parser)
    add_on_bad_recording(
        parser,
        "a truncated or invalid recording (NaN, wrong shape, missing key, zero steps, joint "
        "limits): 'error' (default) stops before anything is written; 'quarantine' leaves the "
        "bad episodes out and lists them in quarantine.json",
    )
    parser.set_defaults(handler=_build)


def _build(args: argparse.Namespace) -> int:
    import os

    from xembody.errors import UsageError

    if args.image_size is not None and args.image_size < 1:
        raise UsageError(f"--image-size: expected a positive integer, found {args.image_size}")
    if args.workers < 1:
        raise UsageError(f"--workers: expected a positive integer, found {args.workers}")
    configs = [c.strip() for c in args.configs.split(",") if c.strip()]
    if not configs:
        raise UsageError(f"--configs: expected config names, found {args.configs!r}")
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    from xembody.rlds.build import build, resolve_configs

    resolve_configs(configs)  # fail on a bad name before TensorFlow loads
    if args.beam_options and not args.beam:
        raise UsageError("--beam-options: only used with --beam")
    if args.no_progress:
        import tensorflow_datasets as tfds

        tfds.disable_progress_bar()
    summary = build(
        args.raw,
        configs=configs,
        progress=not args.no_progress,
        **picked(args, "data_dir", "image_size", "beam", "workers", "beam_options", "verbose",
                 "on_bad_recording"),
    )  # fmt: skip
    print()
    print(summary.table())
    quarantined = sum(r.num_quarantined for r in summary.results)
    print(
        f"\n{len(summary.results)} config(s) in {summary.data_dir}; {quarantined} episode(s) "
        "quarantined (see quarantine.json beside the data)"
    )
    for r in summary.results:
        print(f"  xdemo/{r.config}: {r.version_dir}")
    return 0
