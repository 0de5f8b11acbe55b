"""The one progress bar of every long command: a tqdm bar on a terminal, else one line per 10 %.

:func:`progress_bar` returns an object with ``update(n)``, ``set_postfix(**values)``,
``close()`` and ``enabled``. On a terminal (``sys.stderr.isatty()``) it is a tqdm bar. Elsewhere
(a log file, a pipe, CI) it writes one line to stderr each time another tenth of ``total`` is done, and one at
the end, so a long job's log grows by about a dozen lines, not by a refresh every fraction of a
second; with ``total=None`` (a count not known in advance) one line at 1, 2, 4, 8, ... items and
one with the count at the end. ``enabled=False`` (``--no-progress``) shows nothing.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable, Iterator
from typing import Any, TextIO, TypeVar

__all__ = ["progress_bar", "tracked"]

T = TypeVar("T")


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
    and at the end; without a total ``desc: 16 ep 4 s, 4.00 ep/s`` at each power of two."""

    enabled = True

    def __init__(
        self, total: int | None, desc: str, unit: str, initial: int, stream: TextIO
    ) -> None:
        self.total, self.desc, self.unit, self.n = total, desc, unit, initial
        self.stream = stream
        self.start = time.monotonic()
        self.postfix = ""
        self.shown = self._mark()
        self.printed = -1  # the count of the last line
        self.closed = False

    def _mark(self) -> int:
        """The tenths done (with a total), else the bit length of the count (1, 2, 4, 8, ...)."""
        if self.total is None:
            return self.n.bit_length()
        return 10 * self.n // self.total if self.total > 0 else 10

    def _line(self) -> None:
        elapsed = time.monotonic() - self.start
        rate = self.n / elapsed if elapsed > 0 else 0.0
        extra = f", {self.postfix}" if self.postfix else ""
        if self.total is None:
            done = f"{self.n} {self.unit}"
        else:
            pct = 100 * self.n // self.total if self.total > 0 else 100
            done = f"{pct}% ({self.n}/{self.total} {self.unit})"
        self.stream.write(f"{self.desc}: {done} {elapsed:.0f} s, {rate:.2f} {self.unit}/s{extra}\n")
        self.stream.flush()
        self.printed = self.n

    def update(self, n: int = 1) -> None:
        self.n += n
        mark = self._mark()
        if mark > self.shown:
            self.shown = mark
            self._line()

    def set_postfix(self, refresh: bool = False, **values: Any) -> None:
        self.postfix = ", ".join(f"{k}={v}" for k, v in values.items())

    def close(self) -> None:
        # with a total: a run stopped early says where; without: the final count, once
        last = self.shown < 10 if self.total is not None else 0 < self.n != self.printed
        if not self.closed and last:
            self._line()
        self.closed = True


def progress_bar(
    total: int | None,
    desc: str,
    unit: str = "it",
    *,
    enabled: bool = True,
    initial: int = 0,
    leave: bool = True,
    stream: TextIO | None = None,
) -> Any:
    """A progress display over ``total`` items (None: a count not known in advance; see the
    module docstring)."""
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


def tracked(
    items: Iterable[T], total: int | None, desc: str, unit: str = "it", *, enabled: bool = True
) -> Iterator[T]:
    """``items``, a :func:`progress_bar` advanced by one for each; closed when they end (not on
    an error, whose message is then the last line)."""
    bar = progress_bar(total, desc, unit, enabled=enabled)
    for item in items:
        yield item
        bar.update(1)
    bar.close()
