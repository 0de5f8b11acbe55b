"""Arguments and output shared by several subcommands (one definition each)."""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")

REGISTRY_HELP = "user registry file (default: $XEMBODY_REGISTRY)"
DATA_DIR_HELP = "TFDS data dir (default: $TFDS_DATA_DIR or ~/tensorflow_datasets)"


def add_command(subparsers: Any, name: str, summary: str, details: str) -> argparse.ArgumentParser:
    """The subcommand ``name``: ``summary`` in the command list, ``details`` (a paragraph, line
    breaks and indentation folded into spaces) in its own ``--help``."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        name, help=summary, description=" ".join(details.split())
    )
    return parser


def add_registry(parser: argparse.ArgumentParser) -> None:
    """``--registry FILE``: a user registry beside the built-ins."""
    parser.add_argument("--registry", help=REGISTRY_HELP)


def add_data_dir(parser: argparse.ArgumentParser, help: str = DATA_DIR_HELP) -> None:
    """``--data-dir DIR``: the TFDS data dir."""
    parser.add_argument("--data-dir", help=help)


def add_on_bad_recording(parser: argparse.ArgumentParser, help: str) -> None:
    """``--on-bad-recording {error,quarantine}`` (default ``error``)."""
    parser.add_argument(
        "--on-bad-recording", choices=("error", "quarantine"), default="error", help=help
    )


def add_start(parser: argparse.ArgumentParser, help: str, default: str = "canonical") -> None:
    """``--start``: how the arms are placed at reset (:data:`xembody.tasks.START_MODES`)."""
    from xembody.tasks import START_MODES

    parser.add_argument("--start", choices=START_MODES, default=default, help=help)


def picked(args: argparse.Namespace, *names: str, **overrides: Any) -> dict[str, Any]:
    """``{name: args.<name>}`` for each of ``names``, then ``overrides``: options as keywords."""
    return {**{name: getattr(args, name) for name in names}, **overrides}


def config_from_args(cls: type[T], args: argparse.Namespace, **overrides: Any) -> T:
    """A ``cls`` dataclass from the ``args`` attributes named like its fields, then
    ``overrides`` (fields without a same-named option keep their defaults)."""
    names = [f.name for f in dataclasses.fields(cls) if hasattr(args, f.name)]  # type: ignore[arg-type]
    return cls(**picked(args, *names, **overrides))


def write_text_report(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` atomically (parents created); returns the path."""
    from xembody._atomic import atomic_write_text

    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(target, text)
    return target


__all__ = [
    "DATA_DIR_HELP",
    "REGISTRY_HELP",
    "add_command",
    "add_data_dir",
    "add_on_bad_recording",
    "add_registry",
    "config_from_args",
    "picked",
    "write_text_report",
]
