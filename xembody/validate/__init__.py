"""xembody.validate: the validation stage. One set of checks over an episode-reader interface.

Sources (one reader each, :mod:`xembody.validate.readers`): a built ``xdemo`` config read as a
consumer reads it (``validate_dataset("xdemo/all", data_dir)``), a LeRobot export
(``validate_lerobot(dir)``) and raw recordings (``validate_raw(dir)``). Every check runs on what
the reader delivers and returns :class:`Finding` objects collected in a :class:`ValidationReport`
(``report.ok``, ``report.table()``, ``report.to_json()``); a check that needs data the source lacks
is reported as ``n/a``. Check ids: ``structure.*`` (:mod:`.layout`, :mod:`.statistics`,
:mod:`.structure`), ``numbers.*`` (:mod:`.numeric`), ``physics.*`` (:mod:`.physics`,
:mod:`.gripper_timing`), ``cross.*`` (:mod:`.cross`). Importing this package is light:
TensorFlow, h5py, pyarrow and matplotlib load when a source is read.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from xembody._lazy import lazy_exports
from xembody.validate.report import ALL, Finding, Severity, ValidationReport

if TYPE_CHECKING:
    from xembody.validate.episodes import EpisodeData, EpisodeReader, LoadedDataset
    from xembody.validate.plots import write_plots
    from xembody.validate.readers.tfds import load_dataset
    from xembody.validate.run import (
        check_ids,
        validate,
        validate_dataset,
        validate_lerobot,
        validate_raw,
    )

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "EpisodeData": "xembody.validate.episodes",
        "EpisodeReader": "xembody.validate.episodes",
        "LoadedDataset": "xembody.validate.episodes",
        "check_ids": "xembody.validate.run",
        "validate": "xembody.validate.run",
        "validate_dataset": "xembody.validate.run",
        "validate_lerobot": "xembody.validate.run",
        "validate_raw": "xembody.validate.run",
        "load_dataset": "xembody.validate.readers.tfds",
        "write_plots": "xembody.validate.plots",
    },
)

__all__ = [
    "ALL",
    "EpisodeData",
    "EpisodeReader",
    "Finding",
    "LoadedDataset",
    "Severity",
    "ValidationReport",
    "check_ids",
    "load_dataset",
    "validate",
    "validate_dataset",
    "validate_lerobot",
    "validate_raw",
    "write_plots",
]
