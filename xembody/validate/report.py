"""Findings and the validation report: a terminal table, a JSON document, an exit status.

Every check emits at least one :class:`Finding` per embodiment it looked at: ``info`` when the
check passed (the message says what was measured), ``warning`` for something a person should look
at, ``error`` for a violated convention, ``n/a`` when the source lacks the data the check needs
(a LeRobot export has no TFDS feature spec, raw recordings no stored state: the finding names what
is missing; such a check neither passes nor fails). :attr:`ValidationReport.ok` is false when any
finding is an error (``xembody validate`` then exits with status 1); warnings never fail a dataset.

Checks are plain functions ``check_x(ctx) -> list[Finding]`` marked with :func:`check`, which
gives them their id and the kinds of data they need (:data:`xembody.validate.episodes.PROVIDES`).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar

Severity = Literal["error", "warning", "info", "n/a"]
SEVERITIES: tuple[Severity, ...] = ("error", "warning", "info", "n/a")
#: Status column of :meth:`ValidationReport.table` per severity.
STATUS: dict[str, str] = {"error": "ERROR", "warning": "warn", "info": "ok", "n/a": "n/a"}
#: ``embodiment`` of a finding about the whole dataset.
ALL = "all"

F = TypeVar("F", bound=Callable[..., Any])


def check(check_id: str, *needs: str) -> Callable[[F], F]:
    """Mark a check function with its id (``physics.fk``) and the data kinds it needs."""

    def mark(fn: F) -> F:
        setattr(fn, "check_id", check_id)  # noqa: B010 - a function attribute, typed by check_id_of
        setattr(fn, "needs", frozenset(needs))  # noqa: B010
        return fn

    return mark


def check_id_of(fn: Callable[..., Any]) -> str:
    """The id :func:`check` gave ``fn``."""
    return str(getattr(fn, "check_id"))  # noqa: B009


def needs_of(fn: Callable[..., Any]) -> frozenset[str]:
    """The data kinds ``fn`` needs (:func:`check`)."""
    return frozenset(getattr(fn, "needs", ()))


def _json_ready(value: Any) -> Any:
    """``value`` as plain JSON types (numpy scalars/arrays -> numbers/lists, NaN -> None)."""
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, Mapping):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    if hasattr(value, "tolist"):
        return _json_ready(value.tolist())
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return float(value) if math.isfinite(value) else None
    return str(value)


@dataclass(frozen=True)
class Finding:
    """One result of one check for one embodiment (or :data:`ALL`).

    ``check`` is a dotted id (``physics.fk``); ``value`` the measured number(s), JSON-ready.
    """

    check: str
    embodiment: str
    severity: Severity
    message: str
    value: Any = None

    def __post_init__(self) -> None:
        if self.severity not in SEVERITIES:
            from xembody.errors import ConfigError

            raise ConfigError(
                f"Finding.severity: expected one of {', '.join(SEVERITIES)}, found "
                f"{self.severity!r}"
            )
        object.__setattr__(self, "value", _json_ready(self.value))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ValidationReport:
    """All findings of one ``validate_dataset`` run.

    ``episodes``/``steps``: per embodiment counts of what was read; ``plots``: PNG files written.
    """

    dataset: str
    version_dir: str
    split: str
    findings: tuple[Finding, ...]
    episodes: Mapping[str, int] = field(default_factory=dict)
    steps: Mapping[str, int] = field(default_factory=dict)
    plots: tuple[str, ...] = ()
    #: the reader that delivered the episodes: ``tfds``, ``lerobot`` or ``raw``
    source: str = "tfds"

    @property
    def ok(self) -> bool:
        """No finding is an error."""
        return not any(f.severity == "error" for f in self.findings)

    @property
    def errors(self) -> tuple[Finding, ...]:
        return tuple(f for f in self.findings if f.severity == "error")

    @property
    def warnings(self) -> tuple[Finding, ...]:
        return tuple(f for f in self.findings if f.severity == "warning")

    def select(
        self,
        check: str | None = None,
        embodiment: str | None = None,
        severity: Severity | None = None,
    ) -> tuple[Finding, ...]:
        """Findings whose check starts with ``check`` (and match the other fields when given)."""
        return tuple(
            f
            for f in self.findings
            if (check is None or f.check == check or f.check.startswith(check + "."))
            and (embodiment is None or f.embodiment == embodiment)
            and (severity is None or f.severity == severity)
        )

    @property
    def not_applicable(self) -> tuple[Finding, ...]:
        return tuple(f for f in self.findings if f.severity == "n/a")

    def counts(self) -> dict[str, int]:
        return {s: sum(f.severity == s for f in self.findings) for s in SEVERITIES}

    def to_dict(self) -> dict[str, Any]:
        return {
            "dataset": self.dataset,
            "source": self.source,
            "version_dir": self.version_dir,
            "split": self.split,
            "ok": self.ok,
            "counts": self.counts(),
            "episodes": dict(self.episodes),
            "steps": dict(self.steps),
            "plots": list(self.plots),
            "findings": [f.to_dict() for f in self.findings],
        }

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent) + "\n"

    def table(self, *, width: int = 100, verbose: bool = True) -> str:
        """``check | embodiment | status | detail`` rows (``verbose=False``: problems only)."""
        rows = [("check", "embodiment", "status", "detail")]
        shown = [f for f in self.findings if verbose or f.severity in ("error", "warning")]
        rows += [(f.check, f.embodiment, STATUS[f.severity], f.message) for f in shown]
        w0 = max(len(r[0]) for r in rows)
        w1 = max(len(r[1]) for r in rows)
        w2 = max(len(r[2]) for r in rows)
        detail_width = max(30, width - w0 - w1 - w2 - 9)
        lines = []
        for i, (check, emb, status, detail) in enumerate(rows):
            chunks = _wrap(detail, detail_width)
            lines.append(f"{check:<{w0}} | {emb:<{w1}} | {status:<{w2}} | {chunks[0]}")
            pad = f"{'':<{w0}} | {'':<{w1}} | {'':<{w2}} | "
            lines += [pad + c for c in chunks[1:]]
            if i == 0:
                lines.append(
                    f"{'-' * w0}-+-{'-' * w1}-+-{'-' * w2}-+-{'-' * min(detail_width, 40)}"
                )
        c = self.counts()
        eps = ", ".join(f"{k} {v}" for k, v in self.episodes.items())
        lines.append("")
        lines.append(
            f"{self.dataset} ({self.split}): {sum(self.episodes.values())} episodes ({eps}); "
            f"{c['error']} error(s), {c['warning']} warning(s), {c['info']} passed"
            + (f", {c['n/a']} not applicable" if c["n/a"] else "")
            + " -> "
            + ("OK" if self.ok else "FAILED")
        )
        return "\n".join(lines)


def _wrap(text: str, width: int) -> list[str]:
    """``text`` in lines of at most ``width`` characters, broken at spaces."""
    words = text.split(" ")
    lines: list[str] = []
    current = ""
    for word in words:
        if current and len(current) + 1 + len(word) > width:
            lines.append(current)
            current = word
        else:
            current = f"{current} {word}" if current else word
    lines.append(current)
    return lines


def examples(items: list[str], limit: int = 2) -> str:
    """The first ``limit`` of ``items`` joined for a message, with the count of the rest."""
    shown = "; ".join(items[:limit])
    return shown + (f"; ... ({len(items) - limit} more)" if len(items) > limit else "")


def outcome(
    check_id: str,
    embodiment: str,
    ok: str,
    *,
    errors: Sequence[str] = (),
    warnings: Sequence[str] = (),
    value: Any = None,
) -> list[Finding]:
    """The findings of one check for one embodiment from its lists of problems: an ``error``
    naming the first ``errors``, a ``warning`` naming the first ``warnings``, or, when both are
    empty, one ``info`` saying ``ok`` (with ``value``)."""
    levels: tuple[tuple[Severity, Sequence[str]], ...] = (("error", errors), ("warning", warnings))
    out = [
        Finding(check_id, embodiment, severity, examples(list(items)), len(items))
        for severity, items in levels
        if items
    ]
    return out or [Finding(check_id, embodiment, "info", ok, value)]


def sort_findings(findings: Iterable[Finding], order: Iterable[str]) -> tuple[Finding, ...]:
    """Findings grouped by check in ``order`` (others after), then by embodiment (``all`` last)."""
    rank = {name: i for i, name in enumerate(order)}
    items = list(findings)
    return tuple(
        sorted(
            items,
            key=lambda f: (
                rank.get(f.check, len(rank)),
                f.check,
                f.embodiment == ALL,
                f.embodiment,
            ),
        )
    )


__all__ = [
    "ALL",
    "SEVERITIES",
    "STATUS",
    "Finding",
    "Severity",
    "ValidationReport",
    "check",
    "check_id_of",
    "examples",
    "needs_of",
    "outcome",
    "sort_findings",
]
