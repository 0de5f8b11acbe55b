"""xembody.rlds: the TFDS builder ``xdemo`` (RLDS episodes) and ``xembody build``.

``import xembody.rlds`` is light; TensorFlow Datasets loads when the builder is used. Names below
are imported on first access.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from xembody._lazy import lazy_exports

if TYPE_CHECKING:
    from xembody.rlds.build import BuildSummary, ConfigBuildResult, beam_pipeline_options, build
    from xembody.rlds.features import FeatureLayout, feature_spec, tfds_features
    from xembody.rlds.locate import DatasetLocation, default_data_dir, locate
    from xembody.rlds.oxe import (
        OXE_DATASET_CONFIG,
        octo_dataset_kwargs,
        openvla_dataset_kwargs,
        standardize,
        unscale_action,
    )
    from xembody.rlds.plan import BuildPlan, QuarantinedEpisode, make_plan
    from xembody.rlds.splits import assign_sessions
    from xembody.rlds.statistics import consumer_statistics, read_xembody_statistics
    from xembody.rlds.synthetic import synthetic_episode, write_synthetic_recordings
    from xembody.rlds.version import XDEMO_VERSION
    from xembody.rlds.xdemo import Xdemo, XdemoConfig

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "BuildSummary": "xembody.rlds.build",
        "ConfigBuildResult": "xembody.rlds.build",
        "beam_pipeline_options": "xembody.rlds.build",
        "build": "xembody.rlds.build",
        "DatasetLocation": "xembody.rlds.locate",
        "default_data_dir": "xembody.rlds.locate",
        "locate": "xembody.rlds.locate",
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
    },
)

__all__ = [
    "OXE_DATASET_CONFIG",
    "XDEMO_VERSION",
    "BuildPlan",
    "BuildSummary",
    "ConfigBuildResult",
    "DatasetLocation",
    "FeatureLayout",
    "QuarantinedEpisode",
    "Xdemo",
    "XdemoConfig",
    "assign_sessions",
    "beam_pipeline_options",
    "build",
    "consumer_statistics",
    "default_data_dir",
    "feature_spec",
    "locate",
    "make_plan",
    "octo_dataset_kwargs",
    "openvla_dataset_kwargs",
    "read_xembody_statistics",
    "standardize",
    "synthetic_episode",
    "tfds_features",
    "unscale_action",
    "write_synthetic_recordings",
]
