"""The ``xembody`` command line.

Each subcommand lives in its own module under ``xembody/cli/`` exposing ``register(subparsers)``;
the module is listed in :data:`COMMAND_MODULES` only once the command works. Handlers import heavy
dependencies (TensorFlow, robosuite, torch) themselves, so ``xembody --help`` stays fast.

Any :class:`~xembody.errors.XEmbodyError` becomes ``error: <message>`` on stderr and exit status 2,
never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from xembody._version import __version__
from xembody.errors import XEmbodyError

#: Subcommand modules, in the order ``--help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "robots",
    "collect",
    "build",
    "validate",
    "diagnose",
    "trace",
    "ingest",
    "audit",
    "card",
    "export",
    "demo",
    "results",
)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors exit with status 2 and one ``error:`` line."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        sys.stderr.write(f"error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="xembody",
        description="Make robot demonstrations from different robot arms comparable and poolable.",
    )
    parser.add_argument("--version", action="version", version=f"xembody {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        module = importlib.import_module(f"xembody.cli.{name}")
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 0 if args.command is None else 2
    from xembody.cli._common import registry_for

    try:
        with registry_for(args):
            code = handler(args)
    except XEmbodyError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
