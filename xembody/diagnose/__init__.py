"""Diagnose: does pooling robots in the common representation help behaviour cloning?

Heavy modules (torch, TensorFlow) load on first use of the names below.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from xembody._lazy import lazy_exports
from xembody.diagnose.stats import Proportion, Verdict, verdict, wilson_interval

if TYPE_CHECKING:
    from xembody.diagnose.alignment import alignment_report
    from xembody.diagnose.data import load_episodes, load_transitions
    from xembody.diagnose.evaluate import RolloutPool
    from xembody.diagnose.experiment import DiagnoseConfig, DiagnoseResult, run_diagnostic
    from xembody.diagnose.failures import classify_rollout
    from xembody.diagnose.train import train_bc

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "DiagnoseConfig": "xembody.diagnose.experiment",
        "DiagnoseResult": "xembody.diagnose.experiment",
        "run_diagnostic": "xembody.diagnose.experiment",
        "load_transitions": "xembody.diagnose.data",
        "load_episodes": "xembody.diagnose.data",
        "alignment_report": "xembody.diagnose.alignment",
        "classify_rollout": "xembody.diagnose.failures",
        "RolloutPool": "xembody.diagnose.evaluate",
        "train_bc": "xembody.diagnose.train",
    },
)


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
