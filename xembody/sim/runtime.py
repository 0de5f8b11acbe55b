"""Process-level defaults applied before heavy simulators load.

``MUJOCO_GL=egl`` where unset (software rendering on machines without a display), and robosuite's
import-time chatter about private macro files and optional models silenced. Real errors are kept.
"""

from __future__ import annotations

import logging
import os
import warnings

_DONE = False


def configure_simulation_runtime() -> None:
    """Set rendering defaults and quiet robosuite's import-time warnings (idempotent)."""
    global _DONE
    if _DONE:
        return
    _DONE = True
    os.environ.setdefault("MUJOCO_GL", "egl")
    if os.environ["MUJOCO_GL"] == "egl":
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    warnings.filterwarnings("ignore", message=".*macro.*")
    warnings.filterwarnings("ignore", message=".*mimicgen.*")
    warnings.filterwarnings("ignore", category=DeprecationWarning, module="robosuite")

    class _DropOptional(logging.Filter):
        _NOISE = (
            "private macro",
            "macros_private",
            "setup_macros",
            "robosuite_models",
            "mink",
            "mimicgen",
        )

        def filter(self, record: logging.LogRecord) -> bool:
            message = record.getMessage()
            return record.levelno >= logging.ERROR or not any(n in message for n in self._NOISE)

    for name in ("robosuite", "robosuite_logs"):
        logging.getLogger(name).addFilter(_DropOptional())


def import_robosuite():  # type: ignore[no-untyped-def]
    """Import robosuite quietly and return the module."""
    configure_simulation_runtime()
    import contextlib
    import io

    buf = io.StringIO()
    with warnings.catch_warnings(), contextlib.redirect_stdout(buf):
        warnings.simplefilter("ignore")
        import robosuite
    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)
    return robosuite
