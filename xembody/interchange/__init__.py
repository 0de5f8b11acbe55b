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

from typing import Any

from xembody.interchange.source import SourceEpisode

_LAZY = {
    "FORMATS": "xembody.interchange.ingest",
    "IngestSummary": "xembody.interchange.ingest",
    "read_source": "xembody.interchange.ingest",
    "to_native": "xembody.interchange.convert",
    "ExportSummary": "xembody.interchange.lerobot_export",
    "export_lerobot": "xembody.interchange.lerobot_export",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'xembody.interchange' has no attribute {name!r}")


__all__ = [
    "FORMATS",
    "ExportSummary",
    "IngestSummary",
    "SourceEpisode",
    "export_lerobot",
    "read_source",
    "to_native",
]
