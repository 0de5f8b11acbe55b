"""xembody.interchange: user recordings in (``xembody ingest``), LeRobot datasets out.

- :func:`xembody.interchange.ingest.ingest` (the ``ingest`` subpackage; the function is not
  re-exported here because the subpackage has its name): robomimic HDF5, the plain HDF5/NPZ layout
  and LeRobot v3 directories of a registered robot -> native recordings for ``xembody build``.
- :func:`export_lerobot` (:mod:`xembody.interchange.lerobot_export`): a built ``xdemo/<config>``
  -> a LeRobotDataset v3.0 directory.

Importing this package is light (numpy only); readers import h5py / pyarrow and the exporter
imports TensorFlow Datasets when called.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from xembody._lazy import lazy_exports
from xembody.interchange.source import SourceEpisode

if TYPE_CHECKING:
    from xembody.interchange.convert import to_native
    from xembody.interchange.ingest import FORMATS, IngestSummary, read_source
    from xembody.interchange.lerobot_export import ExportSummary, export_lerobot

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "FORMATS": "xembody.interchange.ingest",
        "IngestSummary": "xembody.interchange.ingest",
        "read_source": "xembody.interchange.ingest",
        "to_native": "xembody.interchange.convert",
        "ExportSummary": "xembody.interchange.lerobot_export",
        "export_lerobot": "xembody.interchange.lerobot_export",
    },
)


__all__ = [
    "FORMATS",
    "ExportSummary",
    "IngestSummary",
    "SourceEpisode",
    "export_lerobot",
    "read_source",
    "to_native",
]
