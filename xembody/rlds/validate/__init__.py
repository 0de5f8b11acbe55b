"""xembody.rlds.validate: structural, numeric, physical and cross-embodiment checks of ``xdemo``.

``validate_dataset("xdemo/all", data_dir)`` reads a built config the way a consumer does
(``tfds.builder_from_directory``), runs every check and returns a :class:`ValidationReport` of
:class:`Finding` objects (``report.ok``, ``report.table()``, ``report.to_json()``). Check ids:
``structure.*`` (:mod:`.structure`), ``numbers.*`` (:mod:`.numeric`), ``physics.*``
(:mod:`.physics`), ``cross.*`` (:mod:`.cross`). Importing this package is light: TensorFlow, torch
and matplotlib load when a dataset is validated.
"""

from __future__ import annotations

from typing import Any

from xembody.rlds.validate.report import ALL, Finding, Severity, ValidationReport

_LAZY = {
    "validate_dataset": "xembody.rlds.validate.run",
    "check_ids": "xembody.rlds.validate.run",
    "load_dataset": "xembody.rlds.validate.load",
    "write_plots": "xembody.rlds.validate.plots",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "ALL",
    "Finding",
    "Severity",
    "ValidationReport",
    "check_ids",
    "load_dataset",
    "validate_dataset",
    "write_plots",
]
