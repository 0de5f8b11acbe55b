"""``xembody export lerobot``: write a built xdemo config as a LeRobotDataset v3.0 directory."""

from __future__ import annotations

import argparse
from typing import Any

from xembody.cli._common import add_command, add_data_dir, add_group, add_no_progress, add_registry


def register(subparsers: Any) -> None:
    sub = add_group(subparsers, "export", "export a built dataset to another format", "FORMAT")
    p = add_command(
        sub,
        "lerobot",
        "write xdemo/<config> as a LeRobotDataset v3.0 directory",
        """Write a built xdemo/<config> as a LeRobotDataset v3.0 directory (meta/info.json,
        meta/stats.json, meta/tasks.parquet, meta/episodes/, data/; camera frames as PNG inside
        the data parquet; object poses as observation.environment_state; split episode lists in
        meta/xembody.json). One export holds one split (--split, default train: lerobot-train
        trains on every episode of a directory). The export is written beside --out and
        swapped in whole.""",
    )
    _add_options(
        p,
        out="output directory",
        split="the episodes to write (default: train; info.json splits records it)",
        overwrite="replace an existing --out (atomically: readers see the old or the new export)",
    )
    p.set_defaults(handler=_lerobot)
    m = add_command(
        sub,
        "minari",
        "write xdemo/<config> as a local Minari dataset",
        """Write a built xdemo/<config> as a local Minari dataset (Farama's offline-RL standard)
        under --out: T+1 lowdim observations (state, joint_state, object_state), T executed
        actions, rewards, terminations, truncations per episode. A per-robot config records its
        Gymnasium environment (xembody/<Task>-<Robot>-v0), so dataset.recover_environment()
        builds it. Read it back with MINARI_DATASETS_PATH=<out> minari.load_dataset(<id>).""",
    )
    _add_options(
        m,
        out="Minari datasets directory (MINARI_DATASETS_PATH)",
        split="the episodes to write (default: train; the dataset id names it)",
        overwrite="replace an existing dataset",
    )  # --registry: the environment of a per-robot config is made for its robot
    m.set_defaults(handler=_minari)


def _add_options(p: argparse.ArgumentParser, *, out: str, split: str, overwrite: str) -> None:
    """The options every export takes (their help: what each means for that format)."""
    p.add_argument("dataset", help="xdemo/<config>, e.g. xdemo/panda or xdemo/all")
    p.add_argument("--out", required=True, help=out)
    add_data_dir(p)
    p.add_argument("--split", choices=("train", "val", "test", "all"), default="train", help=split)
    p.add_argument("--overwrite", action="store_true", help=overwrite)
    add_registry(p)
    add_no_progress(p)


def _minari(args: argparse.Namespace) -> int:
    from xembody.rlds.minari_export import export_minari

    return _report(export_minari, args)


def _lerobot(args: argparse.Namespace) -> int:
    from xembody.interchange.lerobot_export import export_lerobot

    return _report(export_lerobot, args)


def _report(export: Any, args: argparse.Namespace) -> int:
    """Run ``export`` with the shared arguments and print its summary."""
    summary = export(
        args.dataset, args.out, data_dir=args.data_dir, overwrite=args.overwrite, split=args.split,
        progress=not args.no_progress,
    )  # fmt: skip
    for line in summary.lines():
        print(line)
    return 0
