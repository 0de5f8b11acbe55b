"""The one progress bar of every long command: a tqdm bar on a terminal, else one line per 10 %.

:func:`progress_bar` returns an object with ``update(n)``, ``set_postfix(**values)``,
``close()`` and ``enabled``. On a terminal (``sys.stderr.isatty()``) it is a tqdm bar. Elsewhere
(a log file, a pipe, CI) it writes one line to stderr each time another tenth of ``total`` is done, and one at
the end, so a long job's log grows by about a dozen lines, not by a refresh every fraction of a
second. ``enabled=False`` (``--no-progress``) shows nothing.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

__all__ = ["progress_bar"]


class _Silent:
    enabled = False

    def update(self, n: int = 1) -> None:
        pass

    def set_postfix(self, refresh: bool = False, **values: Any) -> None:
        pass

    def close(self) -> None:
        pass


class _TenthLines:
    """Progress as lines: ``desc: 30% (45/150 ep) 12 s, 3.75 ep/s, steps=980``, at each tenth
    and at the end."""

    enabled = True

    def __init__(self, total: int, desc: str, unit: str, initial: int, stream: TextIO) -> None:
        self.total, self.desc, self.unit, self.n = total, desc, unit, initial
        self.stream = stream
        self.start = time.monotonic()
        self.postfix = ""
        self.shown = self._tenth()
        self.closed = False

    def _tenth(self) -> int:
        return 10 * self.n // self.total if self.total > 0 else 10

    def _line(self) -> None:
        pct = 100 * self.n // self.total if self.total > 0 else 100
        elapsed = time.monotonic() - self.start
        rate = self.n / elapsed if elapsed > 0 else 0.0
        extra = f", {self.postfix}" if self.postfix else ""
        self.stream.write(
            f"{self.desc}: {pct}% ({self.n}/{self.total} {self.unit}) {elapsed:.0f} s, "
            f"{rate:.2f} {self.unit}/s{extra}\n"
        )
        self.stream.flush()

    def update(self, n: int = 1) -> None:
        self.n += n
        tenth = self._tenth()
        if tenth > self.shown:
            self.shown = tenth
            self._line()

    def set_postfix(self, refresh: bool = False, **values: Any) -> None:
        self.postfix = ", ".join(f"{k}={v}" for k, v in values.items())

    def close(self) -> None:
        if not self.closed and self.shown < 10:
            self._line()
        self.closed = True


def progress_bar(
    total: int,
    desc: str,
    unit: str = "it",
    *,
    enabled: bool = True,
    initial: int = 0,
    leave: bool = True,
    stream: TextIO | None = None,
) -> Any:
    """A progress display over ``total`` items (see the module docstring)."""
    out = sys.stderr if stream is None else stream
    if not enabled:
        return _Silent()
    if not out.isatty():
        return _TenthLines(total, desc, unit, initial, out)
    from tqdm import tqdm

    bar = tqdm(
        total=total,
        initial=initial,
        desc=desc,
        unit=unit,
        dynamic_ncols=True,
        leave=leave,
        file=out,
    )
    bar.enabled = True
    return bar
