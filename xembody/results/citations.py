"""Which results numbers the docs cite, and whether a record holds each of them.

Three rules, over README.md and docs/*.md (without the generated pages):

1. **Citing paragraphs.** A paragraph or list item that links a record (``results.md#<name>``
   or ``results/<name>.record.json``) or carries ``<!-- cites <name> -->`` cites that record:
   every number in its prose (inline code and link targets aside) must be one the record holds
   (:func:`record_numbers`: a value of its output JSON in any of the roundings the views and the
   diagnostic print, or a number of its command or machine).
2. **Results tables.** A markdown table row with a percentage cell (``96%``, ``96% (96/98/94)``)
   outside an embedded results block is a pasted results table: render it from a record.
3. **Results in prose.** A percentage or a p-value (``p=0.024``) outside blocks and citing
   paragraphs is a result without a record, unless :data:`NOT_RESULTS` lists its phrase
   (tolerances and thresholds the code defines, not measurements).
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from xembody.results.record import RECORD_SUFFIX, Record, read_records
from xembody.results.render import BLOCK_CLOSE, BLOCK_OPEN, RESULTS_DIR, doc_pages

#: ``(page, regex)`` of phrases holding a percentage or p-value that is not a measurement (a
#: threshold, a tolerance, a definition); each with its reason beside it
NOT_RESULTS: tuple[tuple[str, str], ...] = (
    # ingest's tolerance for "already on the control grid"
    ("docs/interchange.md", r"within 0\.1 % of a\s+period"),
    # the diagnostic's confidence level and its alignment tolerance for the tracking gain
    ("docs/diagnostic.md", r"95% (intervals|interval)"),
    ("docs/diagnostic.md", r"tracking gain 10 %"),
    # the calibration's pass threshold
    ("docs/pipeline.md", r"within 10% of the command"),
    # collect's motor-load limit for the reach check
    ("docs/simulate.md", r"at most 80% of every arm\s+motor's limit"),
    # the audit's tolerance of a tracked command's gain read as a round scale
    ("docs/audit.md", r"within 5 % on every\s+dimension"),
)

_CITE = re.compile(
    r"results\.md#(?P<a>[a-z0-9-]+)"
    r"|results/(?P<b>[a-z0-9-]+)" + re.escape(RECORD_SUFFIX) + r"|<!-- cites (?P<c>[a-z0-9-]+) -->"
)
_NUMBER = re.compile(r"(?<![A-Za-z_\d.])\d+(?:\.\d+)?(?!\d)")
_PERCENT = re.compile(r"(?<![A-Za-z_\d.])\d+(?:\.\d+)?\s?%")
_P_VALUE = re.compile(r"\bp\s?[=<>≤]\s?0?\.\d+")
_TABLE_PERCENT = re.compile(r"^\s*[-+]?\d+(?:\.\d+)?%")
_CODE_SPAN = re.compile(r"`[^`\n]*`")
_LINK_TARGET = re.compile(r"\]\([^)\s]*\)")
_COMMENT = re.compile(r"<!--.*?-->", re.DOTALL)
_FENCE = re.compile(r"^(```|~~~)")
_BLOCK_OPEN = re.compile(BLOCK_OPEN)


@dataclass(frozen=True)
class Problem:
    page: str
    line: int
    message: str

    def __str__(self) -> str:
        return f"{self.page}:{self.line}: {self.message}"


def _walk(value: Any) -> Iterator[float]:
    if isinstance(value, bool):
        return
    if isinstance(value, int | float):
        yield float(value)
    elif isinstance(value, Mapping):
        if isinstance(value.get("successes"), int) and value.get("trials"):
            yield value["successes"] / value["trials"]  # a Proportion's rate
        for v in value.values():
            yield from _walk(v)
    elif isinstance(value, list | tuple):
        for v in value:
            yield from _walk(v)
    elif isinstance(value, str):
        for m in _NUMBER.finditer(value):
            yield float(m.group())


def _forms(x: float) -> set[str]:
    """How a number of a record may appear in the docs: its roundings to 0-4 decimals, and, for
    a rate in [0, 1], its percentage to 0-2 decimals (unsigned: the docs' sign is prose)."""
    x = abs(x)
    forms = set()
    for value in (x, 100 * x) if x <= 1 else (x,):
        for digits in range(5):
            text = f"{value:.{digits}f}"
            forms.add(text)
            if "." in text:
                forms.add(text.rstrip("0").rstrip("."))
    return forms


def record_numbers(record: Record) -> set[str]:
    """Every number ``record`` holds, in the forms the docs may print it (:func:`_forms`):
    its output JSON (with each success count's rate), its command and its machine."""
    numbers: set[str] = set()
    for x in _walk([record.output, record.command, record.machine]):
        numbers |= _forms(x)
    return numbers


@dataclass(frozen=True)
class _Unit:
    """A paragraph or list item of a page, outside code fences and results blocks."""

    line: int
    text: str


def _units(text: str) -> Iterator[_Unit]:
    lines = text.splitlines()
    in_fence = False
    in_block = False
    current: list[str] = []
    start = 0

    def flush() -> Iterator[_Unit]:
        if current:
            yield _Unit(start + 1, "\n".join(current))
        current.clear()

    for i, line in enumerate(lines):
        if _FENCE.match(line.strip()):
            yield from flush()
            in_fence = not in_fence
            continue
        if in_fence:
            continue
        if _BLOCK_OPEN.match(line):
            yield from flush()
            in_block = True
            continue
        if line.startswith(BLOCK_CLOSE):
            in_block = False
            continue
        if in_block:
            continue
        stripped = line.strip()
        new_item = bool(re.match(r"([-*+]|\d+\.)\s", stripped)) or stripped.startswith("|")
        if not stripped or new_item or stripped.startswith("#"):
            yield from flush()
        if stripped:
            if not current:
                start = i
            current.append(line)
            if stripped.startswith(("|", "#")):
                yield from flush()
    yield from flush()


def _prose(text: str) -> str:
    """``text`` without inline code, link targets and comments (numbers there are not cited)."""
    text = _COMMENT.sub(" ", text)
    text = _CODE_SPAN.sub(" ", text)
    text = _LINK_TARGET.sub("]", text)
    return re.sub(r"\bx(?=\d)", " ", text)


def _cited(text: str) -> list[str]:
    return sorted({next(g for g in m.groups() if g) for m in _CITE.finditer(text)})


def check_page(
    page: str,
    text: str,
    records: Mapping[str, Record],
    not_results: Sequence[str] = (),
    numbers: dict[str, set[str]] | None = None,
) -> list[Problem]:
    """The citation problems of one page (module docstring); ``not_results``: regexes of
    phrases that are not results on this page."""
    cache = {} if numbers is None else numbers
    problems = []
    for unit in _units(text):
        names = _cited(unit.text)
        prose = _prose(unit.text)
        if names:
            known = set()
            for name in names:
                record = records.get(name)
                if record is None:
                    problems.append(Problem(page, unit.line, f"cites {name!r}: no such record"))
                    continue
                if name not in cache:
                    cache[name] = record_numbers(record)
                known |= cache[name]
            missing = [
                m.group() for m in _NUMBER.finditer(prose) if m.group() not in known and known
            ]
            if missing:
                problems.append(
                    Problem(
                        page,
                        unit.line,
                        f"number(s) {', '.join(dict.fromkeys(missing))} in a paragraph citing "
                        f"{', '.join(names)} are in no cited record",
                    )
                )
            continue
        if unit.text.lstrip().startswith("|"):
            cells = unit.text.strip().strip("|").split("|")
            if any(_TABLE_PERCENT.match(c) for c in cells):
                problems.append(
                    Problem(
                        page,
                        unit.line,
                        "a results table pasted by hand: embed it as <!-- results NAME VIEW --> "
                        "from a record",
                    )
                )
            continue
        cleaned = prose
        for phrase in not_results:
            cleaned = re.sub(phrase, " ", cleaned)
        found = [m.group() for m in (*_PERCENT.finditer(cleaned), *_P_VALUE.finditer(cleaned))]
        if found:
            problems.append(
                Problem(
                    page,
                    unit.line,
                    f"result(s) {', '.join(found)} cite no record (link docs/results.md#NAME "
                    f"here, or add the phrase to results.citations.NOT_RESULTS if it is not a "
                    f"measurement)",
                )
            )
    return problems


def check_citations(
    root: str | os.PathLike[str] = ".",
    pages: Iterable[Path] | None = None,
    not_results: Sequence[tuple[str, str]] = NOT_RESULTS,
) -> list[Problem]:
    """The citation problems of every page under ``root`` (module docstring)."""
    base = Path(root)
    records = {r.name: r for r in read_records(base / RESULTS_DIR)}
    cache: dict[str, set[str]] = {}
    problems = []
    for page in doc_pages(base) if pages is None else pages:
        phrases = [regex for where, regex in not_results if where == str(page)]
        text = (base / page).read_text()
        problems += check_page(str(page), text, records, phrases, cache)
    return problems


__all__ = ["NOT_RESULTS", "Problem", "check_citations", "check_page", "record_numbers"]
