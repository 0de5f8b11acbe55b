"""The ``xdemo`` dataset version (without importing TensorFlow Datasets).

2.0.0 (from 1.0.0): the state quaternion's hemisphere sign rule, ``episode_metadata/start``, and
the consumer changes (no copied splits, the Octo/OpenVLA statistics layout, float32 features, no
camera features without cameras); the release note is ``xembody.rlds.xdemo.RELEASE_NOTE_2`` and
the card's migration note.
"""

from __future__ import annotations

XDEMO_VERSION = "2.0.0"

__all__ = ["XDEMO_VERSION"]
