"""xembody: make robot demonstrations from different robot arms comparable and poolable.

``import xembody`` is light: it imports neither TensorFlow, robosuite, MuJoCo nor torch. Those load
when the stage that needs them is used.
"""

from __future__ import annotations

from xembody._version import __version__
from xembody.errors import XEmbodyError

__all__ = ["XEmbodyError", "__version__"]
