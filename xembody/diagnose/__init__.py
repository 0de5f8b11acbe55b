"""Diagnose: does pooling robots in the common representation help behaviour cloning?

Heavy modules (torch, TensorFlow) load on first use of the names below.
"""

from __future__ import annotations

import importlib
from typing import Any

from xembody.diagnose.stats import Proportion, Verdict, verdict, wilson_interval

_LAZY = {
    "DiagnoseConfig": "xembody.diagnose.experiment",
    "DiagnoseResult": "xembody.diagnose.experiment",
    "run_diagnostic": "xembody.diagnose.experiment",
    "load_transitions": "xembody.diagnose.data",
    "load_episodes": "xembody.diagnose.data",
    "alignment_report": "xembody.diagnose.alignment",
    "classify_rollout": "xembody.diagnose.failures",
    "RolloutPool": "xembody.diagnose.evaluate",
    "train_bc": "xembody.diagnose.train",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'xembody.diagnose' has no attribute {name!r}")


__all__ = [
    "DiagnoseConfig",
    "DiagnoseResult",
    "Proportion",
    "RolloutPool",
    "Verdict",
    "alignment_report",
    "classify_rollout",
    "load_episodes",
    "load_transitions",
    "run_diagnostic",
    "train_bc",
    "verdict",
    "wilson_interval",
]
