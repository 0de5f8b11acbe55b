"""xembody.rlds: the TFDS builder ``xdemo`` (RLDS episodes) and ``xembody build``.

``import xembody.rlds`` is light; TensorFlow Datasets loads when the builder is used. Names below
are imported on first access.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "BuildSummary": "xembody.rlds.build",
    "ConfigBuildResult": "xembody.rlds.build",
    "beam_pipeline_options": "xembody.rlds.build",
    "build": "xembody.rlds.build",
    "default_data_dir": "xembody.rlds.build",
    "FeatureLayout": "xembody.rlds.features",
    "feature_spec": "xembody.rlds.features",
    "tfds_features": "xembody.rlds.features",
    "BuildPlan": "xembody.rlds.plan",
    "QuarantinedEpisode": "xembody.rlds.plan",
    "make_plan": "xembody.rlds.plan",
    "assign_sessions": "xembody.rlds.splits",
    "XDEMO_VERSION": "xembody.rlds.version",
    "consumer_statistics": "xembody.rlds.statistics",
    "read_xembody_statistics": "xembody.rlds.statistics",
    "OXE_DATASET_CONFIG": "xembody.rlds.oxe",
    "octo_dataset_kwargs": "xembody.rlds.oxe",
    "openvla_dataset_kwargs": "xembody.rlds.oxe",
    "standardize": "xembody.rlds.oxe",
    "unscale_action": "xembody.rlds.oxe",
    "Xdemo": "xembody.rlds.xdemo",
    "XdemoConfig": "xembody.rlds.xdemo",
    "synthetic_episode": "xembody.rlds.synthetic",
    "write_synthetic_recordings": "xembody.rlds.synthetic",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'xembody.rlds' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
