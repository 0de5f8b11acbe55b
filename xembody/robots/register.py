"""Add a robot to a user registry: validate its URDF, build its config, write the file safely.

:func:`register_robot` is what ``xembody robots register`` runs. It

1. resolves the registry file (:func:`resolve_registry_path`): ``registry`` if given, else
   ``$XEMBODY_REGISTRY``; with neither it refuses (a robot written to a file that later commands do
   not read would be silently lost). The package's built-in registry is written only when
   ``registry`` names it explicitly.
2. checks the name (:func:`check_name`): lowercase ``[a-z][a-z0-9_]{0,31}``, not an Open
   X-Embodiment dataset name, not already a built-in or an entry of the user registry.
3. validates the URDF (:func:`~xembody.robots.urdf_validation.validate_urdf`): chain, limits, DoF,
   Jacobian-rank action mask, reach.
4. builds the :class:`~xembody.robots.config.RobotConfig`:

   - ``urdf`` is stored as ``package:example-robot-data/...`` or ``package:xembody/...`` when the
     file lies in those packages, else as an absolute path, so the entry loads from anywhere.
   - workspace, when not given, is estimated from the reach ``R`` (:func:`~xembody.robots.workspace.estimate_workspace`):
     ``x in [0.2 R, 0.7 R]``, ``y in [-0.4 R, 0.4 R]``, ``z in [0, 0.58 R]`` (canonical frame,
     rounded inward to the centimetre): a box in front of the base whose farthest corner lies
     inside the reach sphere (a simulated registration, :mod:`xembody.sim.register`, extends it
     down to the table top).
   - gripper: with ``gripper_joints`` the type is ``parallel`` and ``qpos_closed`` / ``qpos_open``
     come from the first joint's limits (the limit nearer zero is "closed", unless
     ``gripper_qpos`` gives them); without joints it is ``parallel`` with the width range only, or
     ``none`` when the width range is ``(0, 0)`` (then the gripper action dim is masked).

5. under :func:`xembody._atomic.locked` on ``<registry>.lock``, removes temporary files left by
   killed registrations, re-reads the registry, re-checks the name, adds the entry, validates the
   whole new text and replaces the file atomically, so concurrent registrations lose nothing and a
   failure (or a kill) leaves the file byte-identical.
"""

from __future__ import annotations

import json
import math
import os
import sysconfig
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypedDict, Unpack

from xembody._atomic import atomic_write_text, locked, remove_stale_temp_files
from xembody.errors import ConfigError, URDFError
from xembody.robots import registry as _registry
from xembody.robots.config import NAME_PATTERN, GripperConfig, RobotConfig
from xembody.robots.registry import (
    OXE_DATASET_NAMES,
    REGISTRY_ENV,
    SCHEMA_VERSION,
    format_registry_json,
    parse_registry_text,
    read_registry_file,
    read_registry_text,
)
from xembody.robots.transforms import IDENTITY, Transform
from xembody.robots.urdf_validation import MOVABLE_TYPES, UrdfReport, validate_urdf
from xembody.robots.workspace import WORKSPACE_FRACTIONS, estimate_workspace


@dataclass(frozen=True)
class Registration:
    """The outcome of :func:`register_robot`."""

    config: RobotConfig
    report: UrdfReport
    registry_path: Path
    workspace_estimated: bool

    def summary_lines(self) -> list[str]:
        c = self.config
        lines = [f"registered  {c.name!r} in {self.registry_path}", *self.report.summary_lines()]
        for label, T in (("base->canon", c.T_canonical_urdfbase), ("ee->tcp", c.T_ee_tcp)):
            t = ", ".join(f"{v:+.4f}" for v in T.translation)
            q = ", ".join(f"{v:+.4f}" for v in T.quaternion_xyzw)
            lines.append(f"{label:<11} t=({t}) m  q_xyzw=({q})")
        g = c.gripper
        joints = ", ".join(g.joint_names) or "no joints"
        lo, hi = g.width_range
        qpos = (
            f", qpos closed {g.qpos_closed:+.4f} open {g.qpos_open:+.4f}" if g.joint_names else ""
        )
        lines.append(
            f"gripper     {g.type} ({joints}{qpos}), width {lo * 1e3:.1f}..{hi * 1e3:.1f} mm"
        )
        lines.append(f"control     {c.control_hz:g} Hz")
        ws = "  ".join(
            f"{ax}[{a:+.2f}, {b:+.2f}]" for ax, (a, b) in zip("xyz", c.workspace, strict=True)
        )
        how = " (estimated from the reach)" if self.workspace_estimated else ""
        lines.append(f"workspace   {ws} m{how}")
        if c.simulator is not None:
            q = ", ".join(f"{v:+.3f}" for v in c.simulator.init_qpos)
            lines.append(
                f"simulator   {c.simulator.backend}: robosuite {c.simulator.robot} + "
                f"{c.simulator.gripper}, init_qpos ({q}); checked against the URDF"
            )
        lines.append(f"urdf entry  {c.urdf}")
        return lines


def resolve_registry_path(registry: str | os.PathLike[str] | None) -> Path:
    """The user registry file to write (see the module docstring)."""
    if registry is not None and str(registry):
        return Path(registry)
    env = os.environ.get(REGISTRY_ENV)
    if not env:
        raise ConfigError(
            f"--registry: no user registry given; pass --registry PATH or set ${REGISTRY_ENV}=PATH "
            "(the package's built-in registry is never written implicitly)"
        )
    path = Path(env)
    if path.resolve() == _registry.BUILTIN_REGISTRY.resolve():
        raise ConfigError(
            f"${REGISTRY_ENV}: points at the built-in registry {path}; name it with "
            "--registry to write it on purpose"
        )
    return path


def _existing(path: Path) -> tuple[str | None, dict[str, RobotConfig]]:
    """The registry's text (``None`` if the file does not exist) and its validated entries."""
    if not path.exists():
        return None, {}
    text = read_registry_text(path)
    return text, parse_registry_text(text, path)


def _builtin_names(path: Path) -> set[str]:
    builtin = _registry.BUILTIN_REGISTRY
    if path.resolve() == builtin.resolve():
        return set()  # writing the built-in file itself: its entries are checked as user entries
    return set(read_registry_file(builtin))


def check_name(name: str, *, builtins: set[str], user: set[str], registry_path: Path) -> None:
    """Raise :class:`ConfigError` unless ``name`` is a valid, unused, non-OXE registry key."""
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise ConfigError(
            f"name: expected lowercase letters, digits and '_', starting with a letter, at most "
            f"32 characters, found {name!r}"
        )
    if name in OXE_DATASET_NAMES:
        raise ConfigError(
            f"name: {name!r} is an Open X-Embodiment dataset name; choose another (e.g. "
            f"{name + '_arm'!r})"
        )
    if name in builtins:
        raise ConfigError(
            f"name: {name!r} is already registered as a built-in robot "
            f"({_registry.BUILTIN_REGISTRY})"
        )
    if name in user:
        raise ConfigError(f"name: {name!r} is already registered in {registry_path}")


def urdf_entry(urdf: Path) -> str:
    """The registry ``urdf`` value for a file: a ``package:`` form where possible, else absolute."""
    full = Path(urdf).resolve()
    erd = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
    xembody_dir = Path(__file__).resolve().parent.parent
    for prefix, root in (("example-robot-data", erd.resolve()), ("xembody", xembody_dir)):
        if full.is_relative_to(root):
            return f"package:{prefix}/{full.relative_to(root).as_posix()}"
    return str(full)


def _gripper(
    report: UrdfReport,
    joints: Sequence[str],
    width: tuple[float, float],
    qpos: tuple[float, float] | None,
) -> GripperConfig:
    lo, hi = (float(v) for v in width)
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo < 0 or lo > hi:
        raise ConfigError(
            f"gripper_width: expected MIN MAX in metres with 0 <= MIN <= MAX, found {lo:g} {hi:g}"
        )
    if not joints:
        if qpos is not None:
            raise ConfigError("gripper_qpos: given without gripper_joints")
        return GripperConfig(type="none" if hi == 0 else "parallel", width_range=(lo, hi))
    if hi == 0:
        raise ConfigError(
            "gripper_width: 0 0 declares no gripper, but gripper_joints were given "
            f"({', '.join(joints)})"
        )
    seen: set[str] = set()
    for name in joints:
        j = report.joint(name)  # URDFError with a suggestion if unknown
        where = f"{report.path}:{j.line}" if j.line else str(report.path)
        if name in seen:
            raise ConfigError(f"gripper_joints: {name!r} is listed twice")
        seen.add(name)
        if name in report.joint_names:
            raise URDFError(f"{where}: gripper joint {name!r} is an arm joint of the chain")
        if j.type not in MOVABLE_TYPES:
            raise URDFError(
                f"{where}: gripper joint {name!r} is {j.type}, expected a movable joint"
            )
    if qpos is not None:
        closed, opened = (float(v) for v in qpos)
        if not (math.isfinite(closed) and math.isfinite(opened)) or closed == opened:
            raise ConfigError(
                f"gripper_qpos: expected two different finite numbers, found {closed!r} {opened!r}"
            )
        qpos = (closed, opened)
    from xembody.robots.gripper_joints import gripper_joints

    found = gripper_joints(report.path, {j.name: j for j in report.joints}, joints, qpos)
    return GripperConfig(
        type="parallel",
        joint_names=tuple(j.name for j in found),
        qpos_closed=found[0].closed,
        qpos_open=found[0].open,
        width_range=(lo, hi),
        joint_qpos=tuple((j.closed, j.open) for j in found) if len(found) > 1 else (),
    )


class EntryFields(TypedDict, total=False):
    """The optional registry-entry fields of :func:`build_config` (its defaults apply)."""

    base_link: str | None
    gripper_joints: Sequence[str]
    gripper_qpos: tuple[float, float] | None
    control_hz: float
    workspace: Sequence[tuple[float, float]] | None
    base_transform: Transform
    tcp_offset: Transform
    description: str


def build_config(
    name: str,
    *,
    urdf: str | os.PathLike[str],
    ee_link: str,
    gripper_width: tuple[float, float],
    base_link: str | None = None,
    gripper_joints: Sequence[str] = (),
    gripper_qpos: tuple[float, float] | None = None,
    control_hz: float = 20.0,
    workspace: Sequence[tuple[float, float]] | None = None,
    base_transform: Transform = IDENTITY,
    tcp_offset: Transform = IDENTITY,
    description: str = "",
) -> tuple[RobotConfig, UrdfReport, bool]:
    """Validate the URDF and build the config (no name or registry checks, writes nothing).

    Returns the config, the URDF report, and whether the workspace was estimated.
    """
    if not (isinstance(control_hz, int | float) and math.isfinite(control_hz) and control_hz > 0):
        raise ConfigError(f"control_hz: expected a positive number of Hz, found {control_hz!r}")
    urdf_path = Path(urdf)
    report = validate_urdf(
        urdf_path,
        base_link=base_link,
        ee_link=ee_link,
        T_canonical_urdfbase=base_transform,
        T_ee_tcp=tcp_offset,
    )
    gripper = _gripper(report, tuple(gripper_joints), gripper_width, gripper_qpos)
    estimated = workspace is None
    ws = estimate_workspace(report.reach) if workspace is None else tuple(workspace)
    mask = list(report.action_mask)
    mask[6] = gripper.type != "none"
    config = RobotConfig(
        name=name,
        urdf=urdf_entry(urdf_path),
        base_link=report.base_link,
        ee_link=report.ee_link,
        joint_names=report.joint_names,
        joint_limits=report.joint_limits,
        gripper=gripper,
        T_canonical_urdfbase=base_transform,
        T_ee_tcp=tcp_offset,
        control_hz=float(control_hz),
        workspace=ws,
        action_mask=tuple(mask),
        description=description
        or f"{report.robot_name or urdf_path.stem} (registered from {urdf_path.name})",
    )
    return config, report, estimated


#: A step that completes a built config before it is written (``(config, workspace_estimated) ->
#: config``): the simulated registration (:func:`xembody.sim.register.register_simulated_robot`)
#: passes one that adds the simulator and runs the check. It raises to write nothing.
CompleteStep = Callable[[RobotConfig, bool], RobotConfig]


def register_robot(
    name: str,
    *,
    urdf: str | os.PathLike[str],
    ee_link: str,
    gripper_width: tuple[float, float] | None,
    registry: str | os.PathLike[str] | None = None,
    lock_timeout: float = 60.0,
    complete: CompleteStep | None = None,
    **fields: Unpack[EntryFields],
) -> Registration:
    """Validate and add robot ``name`` to the user registry; see the module docstring.

    ``urdf``, ``ee_link``, ``gripper_width`` and the :class:`EntryFields` are those of
    :func:`build_config` (with its defaults). ``complete`` (:data:`CompleteStep`) may replace the
    built config before it is written; with it ``gripper_width`` may be ``None`` (the step sets
    the width).

    Raises :class:`~xembody.errors.XEmbodyError` subclasses (``ConfigError``, ``RegistryError``,
    ``URDFError``); on any error the registry file is left untouched.
    """
    if gripper_width is None and complete is None:
        raise ConfigError(
            "gripper_width: required (MIN MAX in metres) unless --simulate measures it (own "
            "gripper) or takes the attached gripper's"
        )
    path = resolve_registry_path(registry)
    if not path.parent.is_dir():
        raise ConfigError(f"--registry: directory {path.parent} does not exist")
    builtins = _builtin_names(path)
    _, current = _existing(path)
    check_name(name, builtins=builtins, user=set(current), registry_path=path)
    config, report, estimated = build_config(
        name, urdf=urdf, ee_link=ee_link, gripper_width=gripper_width or (0.0, 0.08), **fields
    )  # without a width: ``complete`` replaces it
    if complete is not None:
        config = complete(config, estimated)
    with locked(path, timeout=lock_timeout):
        remove_stale_temp_files(path)  # left by a register that was killed mid-write
        text, current = _existing(path)  # re-read inside the lock: others may have written
        check_name(name, builtins=builtins, user=set(current), registry_path=path)
        body: dict[str, Any] = (
            json.loads(text) if text is not None else {"schema": SCHEMA_VERSION, "embodiments": {}}
        )
        entries = dict(body.get("embodiments", {}))
        entries[name] = config.to_dict()
        body["embodiments"] = {n: entries[n] for n in sorted(entries)}
        new_text = format_registry_json(body)
        stored = parse_registry_text(new_text, path)[name]  # the whole file must still validate
        atomic_write_text(path, new_text)
    # the config as stored (transforms are written rounded to 1e-12)
    return Registration(stored, report, path, estimated)


__all__ = [
    "WORKSPACE_FRACTIONS",
    "CompleteStep",
    "EntryFields",
    "Registration",
    "build_config",
    "check_name",
    "estimate_workspace",
    "register_robot",
    "resolve_registry_path",
    "urdf_entry",
]
