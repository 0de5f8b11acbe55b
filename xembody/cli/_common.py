"""Arguments and output shared by several subcommands (one definition each)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

REGISTRY_HELP = "user registry file (default: $XEMBODY_REGISTRY)"
DATA_DIR_HELP = "TFDS data dir (default: $TFDS_DATA_DIR or ~/tensorflow_datasets)"


def add_registry(parser: argparse.ArgumentParser) -> None:
    """``--registry FILE``: a user registry beside the built-ins."""
    parser.add_argument("--registry", help=REGISTRY_HELP)


def add_data_dir(parser: argparse.ArgumentParser, help: str = DATA_DIR_HELP) -> None:
    """``--data-dir DIR``: the TFDS data dir."""
    parser.add_argument("--data-dir", help=help)


def write_text_report(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` atomically (parents created); returns the path."""
    from xembody._atomic import atomic_write_text

    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(target, text)
    return target


__all__ = ["DATA_DIR_HELP", "REGISTRY_HELP", "add_data_dir", "add_registry", "write_text_report"]
