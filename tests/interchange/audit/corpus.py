"""The audit corpus: clean robosuite recordings written in many foreign convention variants.

A :class:`Variant` is a :class:`~xembody.normalize.conventions.Conventions` (the truth), the
layout it is written in, the arm whose episodes it holds, and what the dataset carries besides
the state and the action (joints, timestamps). :data:`VARIANTS` covers every convention item of
issue 32 alone and in combinations of three or more. :func:`build_variant` writes one
(:func:`foreign_arrays` gives its arrays) and :func:`check` compares an audit's findings with the
truth: each determined finding is either right or a *false answer*; an undetermined one must be
among the conventions the variant's data cannot tell (:func:`cannot_tell`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from xembody.normalize.conventions import (
    ActionConventions,
    CommonEpisode,
    Conventions,
    GripperEncoding,
    Scaling,
    StateConventions,
    to_foreign,
)
from xembody.normalize.rotations import EULER_ORDERS
from xembody.robots.transforms import Transform

from .sim_recordings import ARMS

#: Field names per layout: (state, action, joints, gripper joints, timestamps).
KEYS: dict[str, tuple[str, str, str, str, str]] = {
    "rlds": ("observation/state", "action", "observation/joint_state", "observation/gripper_qpos",
             "observation/timestamp"),
    "lerobot": ("observation.state", "action", "observation.joint_state",
                "observation.gripper_qpos", "timestamp"),
    "recordings": ("state", "actions", "joint_positions", "gripper_qpos", "timestamps"),
}  # fmt: skip


@dataclass(frozen=True)
class Variant:
    """One foreign dataset: the truth ``conventions``, ``layout``, ``arm``, whether it holds the
    joints (and the audit is given ``--robot``) and timestamps, the recorded ``motion`` (``wiggle``:
    every axis; ``yaw``: rotations about one axis only) and the ``items`` of issue 32 it varies."""

    name: str
    conventions: Conventions
    layout: str = "recordings"
    arm: str = "panda"
    joints: bool = True
    timestamps: bool = True
    motion: str = "wiggle"
    items: tuple[str, ...] = ()
    #: statistics normalization of the translation, resolved from the data (``mean_std``/``bounds``)
    normalize: str | None = None


COMMON = Conventions.common()
S = COMMON.state
A = COMMON.action


def _s(**kw: Any) -> StateConventions:
    return replace(S, **kw)


def _a(**kw: Any) -> ActionConventions:
    return replace(A, **kw)


def _c(state: StateConventions = S, action: ActionConventions = A, hz: float = 20.0) -> Conventions:
    return Conventions(state, action, hz)


def _euler_state(order: str, kind: str, unit: str = "rad") -> StateConventions:
    return _s(size=7, rotation=f"euler_{order}_{kind}", rotation_unit=unit,
              gripper=GripperEncoding(6, (0.0, 0.08)))  # fmt: skip


BASE = Transform((0.1, -0.05, 0.02), tuple(Rotation.from_euler("z", 30, degrees=True).as_quat()))
TCP = Transform((0.0, 0.0, -0.03), tuple(Rotation.from_euler("z", 90, degrees=True).as_quat()))
JOINT_ACTION = dict(size=8, joints_index=0, gripper=GripperEncoding(7))


def _variants() -> list[Variant]:
    v: list[Variant] = []
    add = v.append
    # 1. action kind
    add(Variant("kind-ee-absolute", _c(action=_a(kind="ee_absolute", rotation="quat_xyzw",
                                                  size=8, gripper=GripperEncoding(7))),
                items=("1",)))  # fmt: skip
    for kind in ("joint_delta", "joint_absolute", "joint_velocity"):
        add(
            Variant(
                f"kind-{kind.replace('_', '-')}",
                _c(action=_a(kind=kind, **JOINT_ACTION)),
                items=("1",),
            )
        )
    # 2. time alignment and rate
    add(Variant("lag-0", _c(action=_a(lag=0)), items=("2",)))
    add(Variant("lag-2", _c(action=_a(lag=2)), items=("2",)))
    add(Variant("rate-10hz", _c(hz=10.0), items=("2",)))
    add(Variant("no-timestamps", _c(), timestamps=False, items=("2",)))
    # 3. translation
    add(Variant("translation-cm", _c(action=_a(translation_unit="cm")), items=("3",)))
    add(Variant("translation-mm", _c(action=_a(translation_unit="mm")), items=("3",)))
    add(Variant("translation-fixed", _c(action=_a(translation_scaling=Scaling.fixed(0.05))),
                items=("3",)))  # fmt: skip
    add(Variant("translation-mean-std", _c(), normalize="mean_std", items=("3",)))
    add(Variant("translation-bounds", _c(), normalize="bounds", items=("3",)))
    # 4. state rotation: every Euler order, extrinsic and intrinsic; quaternions; rotvec; 6-D
    for order in EULER_ORDERS:
        for kind in ("extrinsic", "intrinsic"):
            add(Variant(f"state-euler-{order}-{kind}", _c(state=_euler_state(order, kind)),
                        items=("4",)))  # fmt: skip
    add(Variant("state-euler-deg", _c(state=_euler_state("xyz", "extrinsic", "deg")),
                items=("4",)))  # fmt: skip
    add(Variant("state-quat-wxyz", _c(state=_s(rotation="quat_wxyz")), items=("4",)))
    add(Variant("state-rotvec", _c(state=_s(size=7, rotation="rotvec",
                                            gripper=GripperEncoding(6, (0.0, 0.08)))),
                items=("4",)))  # fmt: skip
    add(Variant("state-rot6d", _c(state=_s(size=10, rotation="rot6d",
                                           gripper=GripperEncoding(9, (0.0, 0.08)))),
                items=("4",)))  # fmt: skip
    add(Variant("state-matrix", _c(state=_s(size=13, rotation="matrix",
                                            gripper=GripperEncoding(12, (0.0, 0.08)))),
                items=("4",)))  # fmt: skip
    # 5. action rotation
    for rep in ("euler_zyx_intrinsic", "euler_xyz_intrinsic", "euler_zyx_extrinsic", "rotvec"):
        add(Variant(f"action-{rep}", _c(action=_a(rotation=rep)), items=("5",)))
    add(Variant("action-quat", _c(action=_a(size=8, rotation="quat_xyzw",
                                            gripper=GripperEncoding(7))), items=("5",)))  # fmt: skip
    add(Variant("action-rot6d", _c(action=_a(size=10, rotation="rot6d",
                                             gripper=GripperEncoding(9))), items=("5",)))  # fmt: skip
    add(Variant("action-deg", _c(action=_a(rotation_unit="deg")), items=("5",)))
    add(Variant("action-tool-frame", _c(action=_a(frame="tool")), items=("5",)))
    add(Variant("action-fixed-0.5", _c(action=_a(rotation_scaling=Scaling.fixed(0.5))),
                items=("5",)))  # fmt: skip
    # 6. gripper
    add(Variant("gripper-first", _c(action=_a(translation_index=1, rotation_index=4,
                                              gripper=GripperEncoding(0))), items=("6",)))  # fmt: skip
    add(Variant("gripper-closed-high", _c(action=_a(gripper=GripperEncoding(6, (0.0, 1.0),
                                                                        "closed_high"))),
                items=("6",)))  # fmt: skip
    add(Variant("gripper-robosuite", _c(action=_a(gripper=GripperEncoding(6, (-1.0, 1.0),
                                                                      "closed_high"))),
                items=("6",)))  # fmt: skip
    add(Variant("gripper-metres", _c(action=_a(gripper=GripperEncoding(6, (0.0, 0.08)))),
                items=("6",)))  # fmt: skip
    add(Variant("gripper-delta", _c(action=_a(gripper=GripperEncoding(6, mode="delta"))),
                items=("6",)))  # fmt: skip
    add(Variant("gripper-toggle", _c(action=_a(gripper=GripperEncoding(6, mode="toggle"))),
                items=("6",)))  # fmt: skip
    add(Variant("gripper-state-closed-high", _c(state=_s(gripper=GripperEncoding(
        7, (0.0, 1.0), "closed_high"))), items=("6",)))  # fmt: skip
    # 7. frames against forward kinematics, quaternion signs
    add(Variant("frames-base", _c(state=_s(base=BASE)), items=("7",)))
    add(Variant("frames-tcp", _c(state=_s(tcp=TCP)), items=("7",)))
    add(Variant("quat-w-nonneg", _c(state=_s(quat_sign="w_nonneg")), items=("7",)))
    # what the data cannot tell
    add(Variant("ee-only", _c(), joints=False, items=("7",)))
    add(Variant("ee-only-no-state-gripper", _c(state=_s(size=7, gripper=GripperEncoding(None))),
                joints=False, items=("6",)))  # fmt: skip
    add(Variant("yaw-only-euler", _c(state=_euler_state("zyx", "intrinsic"),
                                     action=_a(rotation="euler_zyx_intrinsic")),
                motion="yaw", items=("4", "5")))  # fmt: skip
    # combinations of three or more
    combos = [
        ("combo-libero", _c(state=_s(size=7, rotation="rotvec", gripper=GripperEncoding(
            6, (0.0, 0.08))), action=_a(rotation="rotvec", translation_scaling=Scaling.fixed(
            0.05), gripper=GripperEncoding(6, (-1.0, 1.0), "closed_high"))), ("3", "4", "5", "6")),
        ("combo-foreign-e2e", _c(state=_euler_state("zyx", "intrinsic", "deg"), action=_a(
            rotation="euler_zyx_intrinsic", rotation_unit="deg", frame="tool",
            gripper=GripperEncoding(6, (0.0, 1.0), "closed_high")), hz=10.0), ("2", "4", "5", "6")),
        ("combo-wxyz-cm-lag0", _c(state=_s(rotation="quat_wxyz", quat_sign="w_nonneg"),
                                  action=_a(lag=0, translation_unit="cm", rotation="rotvec")),
         ("2", "3", "4", "5", "7")),
        ("combo-6d-tool-toggle", _c(state=_s(size=10, rotation="rot6d", gripper=GripperEncoding(
            9, (0.0, 0.08))), action=_a(frame="tool", rotation="euler_yxz_extrinsic",
            gripper=GripperEncoding(6, mode="toggle"))), ("4", "5", "6")),
        ("combo-absolute-lag2-mm", _c(action=_a(kind="ee_absolute", lag=2, translation_unit="mm",
                                                rotation="euler_xyz_extrinsic")),
         ("1", "2", "3", "5")),
        ("combo-joint-velocity-wxyz-gripper-first", _c(
            state=_s(rotation="quat_wxyz"),
            action=_a(kind="joint_velocity", size=8, joints_index=1,
                      gripper=GripperEncoding(0, (-1.0, 1.0), "closed_high"))),
         ("1", "4", "6")),
        ("combo-frames-deg-fixed", _c(state=_s(base=BASE, tcp=TCP), action=_a(
            rotation_unit="deg", translation_scaling=Scaling.fixed(0.02))), ("3", "5", "7")),
        ("combo-matrix-meanstd-delta-grip", _c(state=_s(size=13, rotation="matrix",
                                                      gripper=GripperEncoding(12, (0.0, 0.08))),
                                               action=_a(gripper=GripperEncoding(6, (0.0, 1.0),
                                                                                 mode="delta"))),
         ("3", "4", "6")),
        ("combo-euler-xzx-lag0-quat-action", _c(state=_euler_state("xzx", "extrinsic"),
                                                action=_a(lag=0, size=8, rotation="quat_wxyz",
                                                          gripper=GripperEncoding(7))),
         ("2", "4", "5")),
        ("combo-ee-only-tool-cm-closed", _c(action=_a(frame="tool", translation_unit="cm",
                                                      gripper=GripperEncoding(6, (0.0, 1.0),
                                                                              "closed_high"))),
         ("3", "5", "6")),
        ("combo-joint-delta-euler-state-10hz", _c(state=_euler_state("yzx", "intrinsic"),
                                                  action=_a(kind="joint_delta", **JOINT_ACTION),
                                                  hz=10.0), ("1", "2", "4")),
    ]  # fmt: skip
    for name, conv, items in combos:
        v.append(Variant(name, conv, joints="ee-only" not in name, items=items,
                         normalize="mean_std" if "meanstd" in name else None))  # fmt: skip
    # arms rotate; layouts alternate between recordings and LeRobot with every fifth variant in
    # RLDS (TFDS writes are the corpus's slowest part), and four variants in all three layouts
    out: list[Variant] = []
    for i, variant in enumerate(v):
        arm = ARMS[i % len(ARMS)] if variant.motion == "wiggle" else "panda"
        layout = "rlds" if i % 5 == 4 else ("recordings", "lerobot")[i % 2]
        out.append(replace(variant, arm=arm, layout=layout))
    for name in ("combo-foreign-e2e", "combo-libero", "kind-joint-delta", "ee-only"):
        base = next(x for x in out if x.name == name)
        for layout in ("rlds", "lerobot", "recordings"):
            if layout != base.layout:
                out.append(replace(base, name=f"{name}@{layout}", layout=layout))
    return out


VARIANTS: tuple[Variant, ...] = tuple(_variants())


# --- writing -------------------------------------------------------------------------------------


def resolved(variant: Variant, clean: Sequence[CommonEpisode]) -> Conventions:
    """The variant's conventions with a statistics normalization computed from the data."""
    c = variant.conventions
    if variant.normalize is None:
        return c
    raw = np.concatenate([to_foreign(c, e).action[:-1, :3] for e in clean])
    if variant.normalize == "mean_std":
        scaling = Scaling(tuple(raw.std(0)), tuple(raw.mean(0)), "mean_std")
    else:
        lo, hi = raw.min(0), raw.max(0)
        scaling = Scaling(tuple((hi - lo) / 2), tuple((hi + lo) / 2), "bounds")
    return replace(c, action=replace(c.action, translation_scaling=scaling))


def foreign_arrays(
    variant: Variant, clean: Sequence[CommonEpisode], gripper_qpos: Sequence[np.ndarray]
) -> tuple[Conventions, list[dict[str, np.ndarray]]]:
    """The truth (normalization resolved) and the episodes' field arrays in the variant's
    layout names."""
    truth = resolved(variant, clean)
    k_state, k_action, k_joints, k_grip, k_time = KEYS[variant.layout]
    episodes = []
    for e, grip in zip(clean, gripper_qpos, strict=True):
        hz = float(truth.control_hz)  # type: ignore[arg-type]
        steps = e.num_steps
        times = np.arange(steps) / hz
        common = CommonEpisode(e.poses, e.gripper_width, e.gripper_open, e.joints, times)
        f = to_foreign(truth, common)
        arrays: dict[str, np.ndarray] = {k_action: f.action}
        if f.state is not None and truth.state.size:
            arrays[k_state] = f.state
        if variant.joints:
            assert e.joints is not None
            arrays[k_joints] = e.joints
            arrays[k_grip] = grip
        if variant.timestamps:
            arrays[k_time] = times[:, None] if variant.layout != "lerobot" else times
        if variant.layout == "lerobot" and not variant.timestamps:
            arrays.pop(k_time, None)
        episodes.append(arrays)
    return truth, episodes


# --- checking ------------------------------------------------------------------------------------


@dataclass
class Tally:
    """Counts over the corpus (``false`` lists each false answer)."""

    variants: int = 0
    determined: int = 0
    recovered: int = 0
    undetermined: int = 0
    false: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "variants": self.variants,
            "determined": self.determined,
            "recovered": self.recovered,
            "undetermined": self.undetermined,
            "false_answers": len(self.false),
            "false": self.false,
            "not_recovered": self.missing,
        }


def cannot_tell(variant: Variant, truth: Conventions) -> set[str]:
    """The findings the variant's data cannot decide (so undetermined is the right answer)."""
    out = set()
    a, s = truth.action, truth.state
    if not variant.timestamps:
        out.add("control_hz")
    if not variant.joints:
        out |= {"state.base", "state.tcp", "state.gripper.range", "state.gripper.polarity"}
        if a.gripper.mode != "toggle":
            out.add("action.gripper.polarity")
    if s.gripper.index is None and not variant.joints:
        out |= {"action.gripper.index", "action.gripper.mode", "action.gripper.range",
                "action.gripper.polarity"}  # fmt: skip
    if variant.motion == "yaw":
        out |= {"state.rotation", "state.rotation_unit", "action.rotation",
                "action.rotation_scale", "state.base", "state.tcp"}  # fmt: skip
    if not str(s.rotation).startswith("quat_"):
        out.add("state.quat_sign")
    elif s.quat_sign == "hemisphere":
        out.add("state.quat_sign")  # gripper-down working poses: w >= 0 may hold as well
    return out


def _close(a: Any, b: Any, rtol: float = 2e-3, atol: float = 1e-6) -> bool:
    return bool(np.allclose(np.asarray(a, float), np.asarray(b, float), rtol=rtol, atol=atol))


def _scaling_equal(found: Any, unit: str, truth_unit: str, truth: Scaling, factors: Mapping[str, float]
                   ) -> bool:  # fmt: skip
    """Two (unit, scaling) pairs describe the same map from physical to stored values."""
    f_scale = np.asarray(found[1].scale) * factors[unit]
    f_off = np.asarray(found[1].offset) * factors[unit]
    t_scale = np.asarray(truth.scale) * factors[truth_unit]
    t_off = np.asarray(truth.offset) * factors[truth_unit]
    spread = float(np.max(np.abs(t_scale)))
    return _close(f_scale, t_scale) and bool(np.all(np.abs(f_off - t_off) <= 2e-3 * spread))


def expected(truth: Conventions, variant: Variant) -> dict[str, Any]:
    """The right value of every finding the audit reports for this variant."""
    from xembody.normalize.conventions import LENGTH_UNITS
    from xembody.normalize.rotations import ANGLE_UNITS

    a, s = truth.action, truth.state
    kind = a.kind
    out: dict[str, Any] = {
        "control_hz": truth.control_hz,
        "action.kind": kind,
        "action.lag": a.lag,
        "state.position_index": s.position_index,
        "state.rotation": s.rotation,
        "state.rotation_index": s.rotation_index,
        "state.position_unit": s.position_unit,
        "state.gripper.index": s.gripper.index,
        "action.gripper.index": a.gripper.index,
        "action.gripper.mode": a.gripper.mode,
        "state.base": s.base,
        "state.tcp": s.tcp,
    }
    if s.rotation == "rotvec" or str(s.rotation).startswith("euler_"):
        out["state.rotation_unit"] = s.rotation_unit
    if str(s.rotation).startswith("quat_"):
        out["state.quat_sign"] = s.quat_sign
    if s.gripper.index is not None:
        out["state.gripper.range"] = s.gripper.range
        out["state.gripper.polarity"] = s.gripper.polarity
    if a.gripper.index is not None:
        out["action.gripper.polarity"] = a.gripper.polarity if a.gripper.mode != "toggle" else (
            "open_high"
        )  # fmt: skip
        out["action.gripper.range"] = (0.0, a.gripper.range[1] - a.gripper.range[0]) if (  # type: ignore[index]
            a.gripper.mode != "absolute") else a.gripper.range  # fmt: skip
    if kind == "ee_delta":
        out["action.frame"] = a.frame
    if kind in ("ee_delta", "ee_absolute"):
        out["action.rotation"] = a.rotation
        out["action.translation"] = (a.translation_unit, a.translation_scaling, LENGTH_UNITS)
        out["action.rotation_scale"] = (a.rotation_unit, a.rotation_scaling, ANGLE_UNITS)
    return out


def check(result: Any, variant: Variant, truth: Conventions, tally: Tally) -> list[str]:
    """Compare an :class:`~xembody.interchange.audit.AuditResult` with the truth; returns the
    problems (false answers, and conventions left undetermined that the data can tell)."""
    tally.variants += 1
    want = expected(truth, variant)
    excused = cannot_tell(variant, truth)
    problems: list[str] = []
    for name, value in want.items():
        try:
            finding = result.finding(name)
        except KeyError:
            problems.append(f"{variant.name}: {name} not reported")
            tally.missing.append(f"{variant.name}: {name}")
            continue
        if not finding.determined:
            tally.undetermined += 1
            if name not in excused:
                problems.append(f"{variant.name}: {name} undetermined ({finding.evidence})")
                tally.missing.append(f"{variant.name}: {name}")
            continue
        tally.determined += 1
        if _matches(name, finding.value, value):
            tally.recovered += 1
        else:
            message = f"{variant.name}: {name} = {finding.answer!r}, truth {value!r}"
            problems.append("FALSE " + message)
            tally.false.append(message)
    return problems


def _matches(name: str, found: Any, want: Any) -> bool:
    if name in ("action.translation", "action.rotation_scale"):
        unit, scaling, factors = want
        return _scaling_equal(found, found[0], unit, scaling, factors)
    if name in ("state.base", "state.tcp"):
        return _close(found.matrix, want.matrix, atol=2e-3)
    if name in ("state.gripper.range", "action.gripper.range"):
        return _close(found, want, atol=2e-3)
    if name == "control_hz":
        return math.isclose(float(found), float(want), rel_tol=1e-3)
    return bool(found == want)


def build_variant(
    variant: Variant,
    clean: Sequence[CommonEpisode],
    gripper_qpos: Sequence[np.ndarray],
    out: Path,
) -> tuple[Conventions, Path]:
    """Write the variant under ``out``; returns the truth and the path to audit."""
    from .writers import write

    truth, episodes = foreign_arrays(variant, clean, gripper_qpos)
    path = write(variant.layout, out / variant.name.replace("@", "-"), episodes,
                 fps=float(truth.control_hz) if variant.layout == "lerobot" else None,  # type: ignore[arg-type]
                 name="foreign_" + variant.name.replace("-", "_").replace("@", "_").replace(".", "_"))  # fmt: skip
    return truth, path


__all__ = ["KEYS", "VARIANTS", "Tally", "Variant", "build_variant", "cannot_tell", "check",
           "expected", "foreign_arrays", "resolved"]  # fmt: skip
