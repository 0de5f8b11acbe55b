"""The audit's output: the human-readable report and the findings as JSON.

:class:`AuditResult` holds what :func:`~xembody.interchange.audit.infer.infer` decided about one
source. :meth:`AuditResult.lines` is the report, one aligned line per convention (field, answer,
confidence, evidence), then the undetermined ones with their reasons; :meth:`AuditResult.to_dict`
is the same as data (``--json``), with the :class:`~xembody.normalize.conventions.Conventions`
they make up.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from xembody.interchange.audit.findings import Finding
from xembody.normalize.conventions import Conventions

#: The ``--json`` document's format version.
AUDIT_FORMAT = 1


@dataclass(frozen=True)
class AuditResult:
    """One source's findings (``findings``, in report order) and conventions."""

    source: str
    layout: str
    num_episodes: int
    num_steps: int
    findings: tuple[Finding, ...]
    conventions: Conventions
    columns: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    robot: str | None = None
    seconds: float = 0.0
    search: Mapping[str, Any] = field(default_factory=dict)
    #: the source fields of each role (``state``, ``action``, ``joints``, ``timestamps``)
    keys: Mapping[str, tuple[str, ...]] = field(default_factory=dict)

    def finding(self, name: str) -> Finding:
        """The finding of a dotted field (``KeyError`` naming the known ones)."""
        for f in self.findings:
            if f.field == name:
                return f
        raise KeyError(f"{name}: no such finding; known: {[f.field for f in self.findings]}")

    @property
    def determined(self) -> tuple[Finding, ...]:
        return tuple(f for f in self.findings if f.determined)

    @property
    def undetermined(self) -> tuple[Finding, ...]:
        return tuple(f for f in self.findings if not f.determined)

    def lines(self) -> list[str]:
        """The human-readable report."""
        head = [
            f"audit of {self.source} ({self.layout}): {self.num_episodes} episodes, "
            f"{self.num_steps} steps" + (f", robot {self.robot}" if self.robot else ""),
        ]
        for role, cols in self.columns.items():
            head.append(f"  {role:<14} {_columns(cols)}")
        rows = [(f.field, f.answer, f.confidence, f.evidence) for f in self.determined]
        body = _table(("convention", "answer", "confidence", "evidence"), rows)
        open_rows = [(f.field, _reason(f)) for f in self.undetermined]
        tail: list[str] = []
        if open_rows:
            tail = ["", f"undetermined ({len(open_rows)}): the data cannot tell"]
            width = max(len(r[0]) for r in open_rows)
            tail += [f"  {name:<{width}}  {reason}" for name, reason in open_rows]
        foot = [
            "",
            f"{len(self.determined)} determined, {len(self.undetermined)} undetermined; "
            f"{self.search.get('search_episodes', '?')} episodes searched "
            f"({self.search.get('hypotheses', '?')} hypotheses) in {self.seconds:.1f} s",
        ]
        return [*head, "", *body, *tail, *foot]

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": AUDIT_FORMAT,
            "source": self.source,
            "layout": self.layout,
            "robot": self.robot,
            "num_episodes": self.num_episodes,
            "num_steps": self.num_steps,
            "columns": {k: list(v) for k, v in self.columns.items()},
            "findings": [f.to_dict() for f in self.findings],
            "conventions": self.conventions.to_dict(),
            "undetermined": self.conventions.undetermined(),
            "seconds": round(self.seconds, 3),
            "search": dict(self.search),
        }

    def card(self, name: str | None = None, robot: Any = None) -> Any:
        """The :class:`~xembody.normalize.card.EmbodimentCard` of these findings (``robot``: the
        :class:`~xembody.robots.config.RobotConfig` audited against, if any)."""
        from xembody.normalize.card import CardKeys, EmbodimentCard, robot_identity

        k = self.keys
        keys = CardKeys(
            state=tuple(k.get("state", ())),
            action=tuple(k.get("action", ())),
            joints=(k.get("joints") or (None,))[0],
            gripper_joints=(k.get("gripper_joints") or (None,))[0],
            timestamps=(k.get("timestamps") or (None,))[0],
        )
        return EmbodimentCard(
            name=name or Path(self.source).name,
            conventions=self.conventions,
            keys=keys,
            robots=(robot_identity(robot),) if robot is not None else (),
            description=f"written by xembody audit from {self.source} ({self.layout}); "
            f"{len(self.undetermined)} conventions left undetermined",
        )

    def write_json(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`to_dict` to ``path`` atomically."""
        from xembody._atomic import atomic_write_text

        target = Path(path)
        atomic_write_text(target, json.dumps(self.to_dict(), indent=2) + "\n")
        return target


def _reason(f: Finding) -> str:
    reason = getattr(f.value, "reason", "")
    return str(reason or f.evidence)


def _columns(cols: Sequence[str]) -> str:
    """``observation/eef_pos[0:3], observation/eef_quat[0:4]``: runs of one field folded."""
    parts: list[str] = []
    i = 0
    while i < len(cols):
        name = cols[i].rsplit("[", 1)[0]
        j = i
        while j + 1 < len(cols) and cols[j + 1].rsplit("[", 1)[0] == name:
            j += 1
        parts.append(f"{name}[{i}:{j + 1}]" if j > i else f"{name}[{i}]")
        i = j + 1
    return ", ".join(parts) if parts else "-"


def _table(header: tuple[str, ...], rows: Sequence[tuple[str, ...]]) -> list[str]:
    if not rows:
        return ["(nothing determined)"]
    widths = [max(len(header[k]), *(len(r[k]) for r in rows)) for k in range(len(header) - 1)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths) + "  {}"
    return [fmt.format(*header), fmt.format(*("-" * w for w in widths), "-" * 8)] + [
        fmt.format(*r) for r in rows
    ]


__all__ = ["AUDIT_FORMAT", "AuditResult"]
