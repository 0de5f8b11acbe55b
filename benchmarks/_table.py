"""One benchmark result row and the table every benchmark prints into."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class BenchRow:
    """One measured figure: xembody's number next to a baseline's, in one unit.

    ``xembody`` and ``baseline`` are rates or times in ``unit``; ``ratio`` is ``xembody /
    baseline`` (for rates, higher is better; a benchmark reporting times says so in ``unit``).
    """

    figure: str
    xembody: float
    baseline: float
    baseline_name: str
    unit: str

    @property
    def ratio(self) -> float:
        return self.xembody / self.baseline if self.baseline else math.inf


def _num(x: float) -> str:
    if not math.isfinite(x):
        return str(x)
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"


HEADER = ("figure", "xembody", "baseline", "ratio")


def table_cells(rows: Sequence[BenchRow]) -> list[tuple[str, str, str, str]]:
    """Each row's cells as :func:`format_table` prints them."""
    return [
        (
            r.figure,
            f"{_num(r.xembody)} {r.unit}",
            f"{_num(r.baseline)} {r.unit} ({r.baseline_name})",
            f"{r.ratio:.2f}x",
        )
        for r in rows
    ]


def format_table(rows: Sequence[BenchRow]) -> str:
    """A plain-text table: figure | xembody | baseline (name) | ratio."""
    header, body = HEADER, table_cells(rows)
    widths = [max(len(line[i]) for line in [header, *body]) for i in range(4)]
    fmt = " | ".join(f"{{:<{w}}}" for w in widths)
    sep = "-+-".join("-" * w for w in widths)
    return "\n".join([fmt.format(*header), sep, *(fmt.format(*line) for line in body)])


__all__ = ["HEADER", "BenchRow", "format_table", "table_cells"]
