"""``xembody ingest``: convert user recordings of a registered robot into native recordings."""

from __future__ import annotations

import argparse
from typing import Any

from xembody.cli._common import (
    add_command,
    add_layout,
    add_no_progress,
    add_on_bad_recording,
    add_raw,
    add_registry,
    add_start,
    picked,
)

FORMAT_HELP = (
    "robomimic: data/demo_N/{obs/robot0_joint_pos, obs/robot0_gripper_qpos, obs/*_image, actions}; "
    "hdf5 / npz: xembody's plain layout (docs/interchange.md); lerobot: a LeRobot v3 directory"
)


def register(subparsers: Any) -> None:
    from xembody.interchange.ingest import FORMATS

    parser = add_command(
        subparsers,
        "ingest",
        "convert recordings of a registered robot into native recordings",
        """Convert recordings of a registered robot (robomimic HDF5, plain HDF5/NPZ, LeRobot v3)
        into native xembody recordings <raw>/<robot>/<task>/session_<k>.h5, which `xembody
        build` turns into xdemo/<robot> and includes in xdemo/all. Joints are matched by name,
        other rates are resampled to the robot's control rate. Every episode is checked as
        `xembody build` checks it before anything is written. With --card, a dataset xembody did
        not write (TFDS/RLDS, LeRobot v3 or recordings) is converted from the conventions its
        embodiment card states (`xembody audit --card` writes one); a convention the card leaves
        undetermined is refused, naming the field.""",
    )
    parser.add_argument(
        "--robot", help="registered robot name (required without --card; default: the card's)"
    )
    parser.add_argument("--format", choices=FORMATS, help=FORMAT_HELP + " (without --card)")
    parser.add_argument(
        "--card",
        help="embodiment card (embodiment.json) stating the dataset's conventions "
        "(docs/conventions.md, 'The embodiment card')",
    )
    add_layout(parser, "with --card: the dataset's layout (default: detected)")
    parser.add_argument("--input", required=True, help="file or directory to read")
    add_raw(
        parser, "where the native recordings are written (default: data/raw)", default="data/raw",
        old="--out",
    )  # fmt: skip
    parser.add_argument("--task", help="task name (default: what the recording says)")
    parser.add_argument("--instruction", help="language instruction (default: the task's)")
    parser.add_argument("--fps", type=float, help="source rate in Hz when it has no timestamps")
    parser.add_argument("--session", type=int, help="session number (default: next free one)")
    parser.add_argument(
        "--episodes-per-session", type=int, help="start a new session every N episodes"
    )
    parser.add_argument(
        "--flip-images",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="flip frames upside down (default: yes for robomimic, whose robosuite frames are "
        "stored bottom-up; no otherwise)",
    )
    parser.add_argument("--overwrite", action="store_true", help="replace existing session files")
    add_start(
        parser,
        "how the robot was placed at reset, recorded in every episode (the source does not "
        "say): native (its own initial joints; default) or canonical (IK to the task's start "
        "TCP pose, as `xembody collect --start canonical`); `xembody diagnose --start` must match",
        default="native",
    )
    add_on_bad_recording(
        parser,
        "what to do with an episode that fails the recording checks of `xembody build` "
        "(NaN/Inf, shapes, timestamps, joint limits, jumps, TCP reach, gripper range): 'error' "
        "(default) stops before anything is written; 'quarantine' writes the good episodes and "
        "lists the bad ones in <raw>/quarantine.json",
    )
    add_registry(parser)
    add_no_progress(parser)
    parser.set_defaults(handler=_ingest)


def _ingest(args: argparse.Namespace) -> int:
    from xembody.errors import UsageError
    from xembody.interchange.ingest import ingest, ingest_card

    if args.card is not None:
        for flag, value in (("--format", args.format), ("--fps", args.fps),
                            ("--flip-images", args.flip_images)):  # fmt: skip
            if value is not None:
                raise UsageError(f"{flag}: not used with --card (the card states the layout)")
        summary = ingest_card(
            args.card,
            args.input,
            args.raw,
            **picked(args, "robot", "layout", "task", "instruction", "session",
                     "episodes_per_session", "registry", "overwrite", "on_bad_recording",
                     "start"),
            progress=not args.no_progress,
        )  # fmt: skip
        for line in summary.lines():
            print(line)
        return 0
    for flag, value in (("--robot", args.robot), ("--format", args.format)):
        if value is None:
            raise UsageError(f"{flag}: required without --card")
    if args.layout is not None:
        raise UsageError("--layout: only used with --card")
    summary = ingest(
        args.robot,
        args.format,
        args.input,
        args.raw,
        **picked(args, "task", "instruction", "fps", "session", "episodes_per_session",
                 "registry", "flip_images", "overwrite", "on_bad_recording", "start"),
        progress=not args.no_progress,
    )  # fmt: skip
    for line in summary.lines():
        print(line)
    return 0
