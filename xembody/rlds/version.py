"""The ``xdemo`` dataset version (without importing TensorFlow Datasets).

3.0.0 (from 2.0.0): every stored action is the motion executed from its observation (the last
step's too, no zero-motion placeholder), ``episode_metadata/final_state`` and
``final_joint_state``. 2.0.0 (from 1.0.0): the state quaternion's hemisphere sign rule,
``episode_metadata/start``, and the consumer changes (no copied splits, the Octo/OpenVLA
statistics layout, float32 features, no camera features without cameras). The release notes are
``xembody.rlds.xdemo.RELEASE_NOTES``, the migration notes in the card
(``xembody.rlds.card.MIGRATION_NOTES``).
"""

from __future__ import annotations

XDEMO_VERSION = "3.0.0"

__all__ = ["XDEMO_VERSION"]
