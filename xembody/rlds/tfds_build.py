"""``python -m xembody.rlds.tfds_build ARGS``: TFDS's own ``tfds build ARGS``, nothing else.

TFDS 4.9.10's ``tfds`` entry point imports all its subcommands at start, and ``build_croissant``
imports ``mlcroissant``, which is not an xembody dependency: without it ``tfds`` stops with
``ModuleNotFoundError: No module named 'mlcroissant'`` before it parses a flag. This module runs
the same ``build`` command (``tensorflow_datasets.scripts.cli.build.Args``: same flags, same code)
without the other subcommands. Where ``mlcroissant`` is installed, ``tfds build`` does the same::

    XEMBODY_IMAGE_SIZE=64 python -m xembody.rlds.tfds_build xembody/rlds/datasets/xdemo \\
        --config panda --data_dir ~/tensorflow_datasets --manual_dir data/raw
"""

from __future__ import annotations

import sys
from typing import Any


def main(argv: list[str] | None = None) -> None:
    """Parse ``argv`` (default ``sys.argv``) as ``tfds build`` does and run it."""
    from absl import app
    from tensorflow_datasets.scripts.cli import build, cli_utils

    parse = cli_utils.make_flags_parser(build.Args, description="tfds build (TFDS's build command)")

    def run(args: Any) -> None:
        args.execute()

    app.run(run, argv=argv if argv is not None else sys.argv, flags_parser=parse)


__all__ = ["main"]

if __name__ == "__main__":
    main()
