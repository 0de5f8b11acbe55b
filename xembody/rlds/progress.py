"""One progress bar per ``xdemo`` config (episodes written, episodes/s, ETA), also under Beam.

Without Beam the builder counts the examples TFDS takes from its generators. With Beam the
examples are made in worker processes, so each worker touches one empty file per finished
episode in a local marker directory and a thread of the building process counts them
(:class:`MarkerCounter`); only used with a runner on this machine (DirectRunner), where that
directory is shared.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import threading
from collections.abc import Callable
from typing import Any


def episode_bar(total: int, desc: str) -> Any:
    """The progress bar (:func:`xembody._progress.progress_bar`) over ``total`` episodes."""
    from xembody._progress import progress_bar

    return progress_bar(total, desc, "ep")


def touch_marker(directory: str, key: str) -> None:
    """Mark episode ``key`` done in ``directory`` (idempotent: a retried bundle counts once)."""
    name = hashlib.sha1(key.encode("utf-8")).hexdigest()
    with open(os.path.join(directory, name), "wb"):
        pass


class MarkerCounter:
    """Counts marker files in a fresh temporary directory and advances a bar to that count."""

    def __init__(self, interval_s: float = 0.5) -> None:
        self.directory = tempfile.mkdtemp(prefix="xdemo-progress-")
        self._interval_s = interval_s
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._shown = 0

    def count(self) -> int:
        try:
            return len(os.listdir(self.directory))
        except FileNotFoundError:
            return 0

    def _advance(self, bar: Any) -> None:
        done = self.count()
        if bar is not None and done > self._shown:
            bar.update(done - self._shown)
            self._shown = done

    def start(self, get_bar: Callable[[], Any]) -> None:
        """Poll in a daemon thread; ``get_bar()`` is read each time (the bar may come later)."""

        def loop() -> None:
            while not self._stop.wait(self._interval_s):
                self._advance(get_bar())
            self._advance(get_bar())

        self._thread = threading.Thread(target=loop, name="xdemo-progress", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Final update, end the thread and remove the directory."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        shutil.rmtree(self.directory, ignore_errors=True)


__all__ = ["MarkerCounter", "episode_bar", "touch_marker"]
