"""One finding per convention, and the decision rule that makes it an answer or "undetermined".

Every convention is decided by hypothesis testing: each candidate value predicts the data (the
next state from the state and the action, or the state from forward kinematics), and its
*residual* is the part of the data it leaves unexplained, relative to the data's own motion
(0 = explains everything, 1 = explains nothing). The profile of a convention is, for each of its
values, the smallest residual of any hypothesis with that value. :func:`decide` turns a profile
into a :class:`Finding` with explicit margins:

- **high**: the winner's residual is at most :data:`HIGH_RESIDUAL` and the runner-up's is at least
  :data:`HIGH_RATIO` times larger;
- **medium**: at most :data:`MEDIUM_RESIDUAL` and at least :data:`MEDIUM_RATIO` times;
- otherwise **undetermined**, with the reason (no value fits, or two values fit alike).

Values the data does not excite (a rotation that never moves) have no residual and are never
chosen. ``low`` marks an answer taken from a plausibility argument rather than a test (the report
says which); a ``low`` answer is still an answer.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from xembody.normalize.conventions import Undetermined

#: The decision rule's margins (module docstring).
HIGH_RESIDUAL = 0.05
HIGH_RATIO = 100.0
MEDIUM_RESIDUAL = 0.3
MEDIUM_RATIO = 10.0
#: Residuals below this are float rounding: ratios are taken against it.
RESIDUAL_FLOOR = 1e-9
CONFIDENCES: tuple[str, ...] = ("high", "medium", "low", "undetermined")


@dataclass(frozen=True)
class Finding:
    """The answer for one convention.

    ``field``: the dotted :class:`~xembody.normalize.conventions.Conventions` field (or a
    report-only name such as ``state.frames``); ``value``: the machine value (an
    :class:`Undetermined` when undetermined); ``answer``: it in words; ``evidence``: how it was
    decided (residuals of the winner and of the runner-up).
    """

    field: str
    value: Any
    answer: str
    confidence: str
    evidence: str
    winner_residual: float | None = None
    runner_up: str | None = None
    runner_up_residual: float | None = None

    @property
    def determined(self) -> bool:
        return self.confidence != "undetermined"

    def to_dict(self) -> dict[str, Any]:
        return {
            "field": self.field,
            "answer": self.answer,
            "value": jsonable(self.value),
            "confidence": self.confidence,
            "evidence": self.evidence,
            "winner_residual": _num(self.winner_residual),
            "runner_up": self.runner_up,
            "runner_up_residual": _num(self.runner_up_residual),
        }


def jsonable(value: Any) -> Any:
    """``value`` as plain JSON data (an undetermined value as ``{"undetermined": reason}``)."""
    from xembody.normalize.conventions import Scaling
    from xembody.robots.transforms import Transform

    if isinstance(value, Undetermined):
        return {"undetermined": value.reason}
    if isinstance(value, Scaling):
        return {"scale": list(value.scale), "offset": list(value.offset),
                "normalization": value.normalization}  # fmt: skip
    if isinstance(value, Transform):
        return {"translation": list(value.translation),
                "quaternion_xyzw": list(value.quaternion_xyzw)}  # fmt: skip
    if isinstance(value, tuple | list):
        return [jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        return value.item()
    return value


def _num(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


def fmt(residual: float | None) -> str:
    """A residual in the report (``2.1e-07``; ``-`` when none)."""
    if residual is None or not math.isfinite(residual):
        return "-"
    return f"{residual:.1e}"


def undetermined(field: str, reason: str, evidence: str = "") -> Finding:
    """A finding that says the data cannot tell, and why."""
    return Finding(field, Undetermined(reason), "undetermined", "undetermined", evidence or reason)


def stated(field: str, value: Any, answer: str, evidence: str, confidence: str = "high") -> Finding:
    """A finding read off the data directly (no competing hypothesis: timestamps, shapes)."""
    return Finding(field, value, answer, confidence, evidence)


def decide(
    field: str,
    profile: Mapping[Any, float],
    *,
    name: Callable[[Any], str] = str,
    unexcited: str = "the data never moves it",
    tie: str | None = None,
) -> Finding:
    """The :class:`Finding` of a profile ``{value: best residual}`` (module docstring's rule).

    NaN residuals are values the data does not test. ``unexcited`` is the reason when no value
    is tested; ``tie`` replaces the generic reason when the best two fit alike.
    """
    tested = sorted(
        ((r, v) for v, r in profile.items() if r is not None and math.isfinite(r)),
        key=lambda item: item[0],
    )
    if not tested:
        return undetermined(field, unexcited)
    r_w, winner = tested[0]
    runner = tested[1] if len(tested) > 1 else None
    r_u = runner[0] if runner else math.inf
    ratio = r_u / max(r_w, RESIDUAL_FLOOR)
    evidence = f"residual {fmt(r_w)}"
    if runner is not None:
        evidence += f" vs {fmt(r_u)} ({name(runner[1])})"
    else:
        evidence += " (the only candidate)"
    if r_w <= HIGH_RESIDUAL and ratio >= HIGH_RATIO:
        confidence = "high"
    elif r_w <= MEDIUM_RESIDUAL and ratio >= MEDIUM_RATIO:
        confidence = "medium"
    else:
        if r_w > MEDIUM_RESIDUAL:
            reason = f"no candidate explains the data (best: {name(winner)}, residual {fmt(r_w)})"
        else:
            reason = tie or (
                f"{name(winner)} and {name(runner[1]) if runner else '?'} fit alike "
                f"(residuals {fmt(r_w)} and {fmt(r_u)}, ratio {ratio:.2g} < {MEDIUM_RATIO:g})"
            )
        return Finding(
            field, Undetermined(reason), "undetermined", "undetermined", f"{evidence}: {reason}",
            r_w, None if runner is None else name(runner[1]), r_u if runner else None,
        )  # fmt: skip
    return Finding(
        field, winner, name(winner), confidence, evidence, r_w,
        None if runner is None else name(runner[1]), r_u if runner else None,
    )  # fmt: skip


__all__ = [
    "CONFIDENCES",
    "HIGH_RATIO",
    "HIGH_RESIDUAL",
    "MEDIUM_RATIO",
    "MEDIUM_RESIDUAL",
    "Finding",
    "decide",
    "fmt",
    "stated",
    "undetermined",
]
