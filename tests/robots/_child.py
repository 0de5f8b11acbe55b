"""Child processes for the registry concurrency and kill tests, started with ``subprocess``.

The tests never ``fork`` the pytest worker: by the time they run it has imported TensorFlow, torch
and MuJoCo, and forking a process that size fails with ``ENOMEM`` where the kernel accounts memory
strictly (as on CI), besides being unsafe with their threads. A fresh interpreter is what a second
``xembody`` command really is.

Usage: ``python _child.py register REGISTRY NAME URDF GO_FILE READY_FILE`` (register once
``GO_FILE`` exists), ``python _child.py hold TARGET READY_FILE RELEASE_FILE`` (hold the registry
lock until ``RELEASE_FILE`` exists), ``python _child.py kill REGISTRY URDF {before,after}``
(register ``arm_x`` and SIGKILL itself just before or just after the atomic ``os.replace``).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

WAIT_S = 60.0


def start(*args: str) -> subprocess.Popen[str]:
    """This file run as a child with ``args``; its stderr is captured for the test's message."""
    return subprocess.Popen(
        [sys.executable, __file__, *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for(path: Path, timeout: float = WAIT_S) -> bool:
    """True once ``path`` exists, False after ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while not path.exists():
        if time.monotonic() > end:
            return False
        time.sleep(0.005)
    return True


def _register(reg: str, name: str, urdf: str, go: str, ready: str) -> int:
    from xembody.errors import XEmbodyError
    from xembody.robots.register import register_robot

    Path(ready).touch()
    if not wait_for(Path(go)):
        return 4
    try:
        register_robot(name, urdf=urdf, ee_link="tool", gripper_width=(0, 0.08), registry=reg)
    except XEmbodyError as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 3
    return 0


def _hold(target: str, ready: str, release: str) -> int:
    from xembody._atomic import locked

    with locked(Path(target)):
        Path(ready).touch()
        wait_for(Path(release))
    return 0


def _kill(reg: str, urdf: str, where: str) -> int:
    from xembody import _atomic
    from xembody.robots.register import register_robot

    def die(*args: object) -> None:
        os.kill(os.getpid(), signal.SIGKILL)

    if where == "before":
        _atomic.os.replace = die  # type: ignore[assignment]
    else:
        _atomic._fsync_directory = die  # type: ignore[assignment]
    register_robot("arm_x", urdf=urdf, ee_link="tool", gripper_width=(0, 0.08), registry=reg)
    return 0  # not reached


if __name__ == "__main__":
    mode, *rest = sys.argv[1:]
    sys.exit({"register": _register, "hold": _hold, "kill": _kill}[mode](*rest))
