"""Arguments and output shared by several subcommands (one definition each)."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import sys
from collections.abc import Iterator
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


def add_group(
    subparsers: Any, name: str, summary: str, metavar: str = "ACTION", bare_exit: int = 2
) -> Any:
    """The command ``name`` whose actions are subcommands; returns their ``subparsers`` (add each
    with :func:`add_command`). ``xembody NAME`` alone prints its help and exits ``bare_exit``."""
    parser = subparsers.add_parser(name, help=summary)
    actions = parser.add_subparsers(dest=f"{name}_command", metavar=metavar)
    parser.set_defaults(handler=lambda args: parser.print_help() or bare_exit)
    return actions


def add_registry(parser: argparse.ArgumentParser) -> None:
    """``--registry FILE``: a user registry beside the built-ins (for the whole command, its
    worker processes included: :func:`registry_for`)."""
    parser.add_argument("--registry", metavar="FILE", help=REGISTRY_HELP)


@contextlib.contextmanager
def registry_for(args: argparse.Namespace) -> Iterator[None]:
    """``$XEMBODY_REGISTRY`` set to ``args.registry`` (when given) while the command runs, so
    every stage and every worker process it starts reads that registry; restored afterwards."""
    from xembody.robots.registry import REGISTRY_ENV

    registry = getattr(args, "registry", None)
    if not registry:
        yield
        return
    old = os.environ.get(REGISTRY_ENV)
    os.environ[REGISTRY_ENV] = str(Path(registry).expanduser().resolve())
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(REGISTRY_ENV, None)
        else:
            os.environ[REGISTRY_ENV] = old


class _Deprecated(argparse.Action):
    """An old spelling of an option: works, and says on stderr which one replaces it."""

    def __init__(self, *args: Any, replacement: str, **kwargs: Any) -> None:
        self.replacement = replacement
        super().__init__(*args, **kwargs)

    def __call__(
        self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
        option_string: str | None = None,
    ) -> None:  # fmt: skip
        sys.stderr.write(f"warning: {option_string} is deprecated; use {self.replacement}\n")
        setattr(namespace, self.dest, self.const if self.nargs == 0 else values)


def add_raw(
    parser: argparse.ArgumentParser,
    help: str,
    *,
    default: str | None = None,
    required: bool = False,
    old: str | None = None,
) -> None:
    """``--raw DIR``: the folder of native recordings, where a command writes them (collect,
    ingest) and where it reads them (build, validate, diagnose). ``old``: a deprecated spelling."""
    parser.add_argument("--raw", metavar="DIR", default=default, required=required, help=help)
    if old is not None:
        parser.add_argument(
            old, dest="raw", metavar="DIR", action=_Deprecated, replacement="--raw",
            help=argparse.SUPPRESS,
        )  # fmt: skip


def add_no_progress(parser: argparse.ArgumentParser) -> None:
    """``--no-progress``: no progress display (:mod:`xembody._progress`)."""
    parser.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bars (without a terminal they print one line per 10%%)",
    )


def add_image_size(parser: argparse.ArgumentParser, default: int, help: str) -> None:
    """``--image-size N``: camera frames of N x N pixels; ``0``: no cameras."""
    parser.add_argument("--image-size", type=int, default=default, metavar="N", help=help)


def add_data_dir(parser: argparse.ArgumentParser, help: str = DATA_DIR_HELP) -> None:
    """``--data-dir DIR``: the TFDS data dir."""
    parser.add_argument("--data-dir", help=help)


def add_on_bad_recording(parser: argparse.ArgumentParser, help: str) -> None:
    """``--on-bad-recording {error,quarantine}`` (default ``error``)."""
    parser.add_argument(
        "--on-bad-recording", choices=("error", "quarantine"), default="error", help=help
    )


def add_layout(parser: argparse.ArgumentParser, help: str) -> None:
    """``--layout {rlds,lerobot,recordings}``: the layout of a dataset xembody did not write
    (:data:`xembody.interchange.audit.sources.LAYOUTS`; default: detected)."""
    from xembody.interchange.audit.sources import LAYOUTS

    parser.add_argument("--layout", choices=LAYOUTS, help=help)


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
    "add_group",
    "add_on_bad_recording",
    "add_registry",
    "config_from_args",
    "picked",
    "write_text_report",
]
