"""The one URDF model: each file parsed once, its serial chains read from it in float64.

:func:`load_urdf` reads the file, parses it once with lxml (which knows line numbers, so every
error is ``path:line: message``), checks its structure, and hands the same element tree to
yourdfpy, which turns ``<origin>``, ``<axis>`` and ``<limit>`` into float64 numbers (``<origin>``
roll-pitch-yaw: ``Rz(yaw) Ry(pitch) Rx(roll)``). :meth:`UrdfModel.chain` is the serial chain from
a base link down to an end-effector link. That chain serves everything: URDF validation
(:mod:`xembody.robots.urdf_validation`: limits, action mask, reach) and forward kinematics,
Jacobian and IK (:mod:`xembody.robots.kinematics`).

Structural failures (raised as :class:`~xembody.errors.URDFError`): unreadable or empty file;
malformed XML; a root that is not ``<robot>``; links or joints without a name, duplicate link or
joint names; joints with an unknown type, a missing or unknown parent/child link, a link with two
parents; malformed ``origin``/``axis``/``limit`` numbers, a zero axis. :meth:`UrdfModel.chain`
adds: unknown base/end-effector links (with the closest names suggested), cycles, no serial chain
from the base link down to the end-effector link, floating, planar or mimic joints in that chain.
"""

from __future__ import annotations

import hashlib
import math
import threading
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from xembody.errors import URDFError, closest

JOINT_TYPES: tuple[str, ...] = (
    "revolute",
    "continuous",
    "prismatic",
    "fixed",
    "floating",
    "planar",
)
MOVABLE_TYPES: tuple[str, ...] = ("revolute", "continuous", "prismatic")

__all__ = [
    "JOINT_TYPES",
    "MOVABLE_TYPES",
    "ChainJoint",
    "JointInfo",
    "UrdfChain",
    "UrdfModel",
    "load_urdf",
    "source_line",
]


@dataclass(frozen=True)
class JointInfo:
    """One ``<joint>`` of the file. ``lower``/``upper`` are NaN when the file gives none."""

    name: str
    type: str
    parent: str
    child: str
    line: int | None
    lower: float = math.nan
    upper: float = math.nan
    has_limit: bool = False
    #: the joint this one mimics (``<mimic joint>``): its position is ``mimic_multiplier`` times
    #: that joint's plus ``mimic_offset`` (URDF defaults 1 and 0)
    mimic: str | None = None
    mimic_multiplier: float = 1.0
    mimic_offset: float = 0.0


@dataclass(frozen=True, eq=False)
class ChainJoint:
    """One joint of a serial chain in float64: ``origin  # (4, 4)`` T_parent_joint and the unit
    ``axis  # (3,)`` in the joint frame (for fixed joints: the file's axis, unused)."""

    info: JointInfo
    origin: np.ndarray
    axis: np.ndarray

    @property
    def name(self) -> str:
        return self.info.name

    @property
    def type(self) -> str:
        return self.info.type

    @property
    def moving(self) -> bool:
        return self.info.type in MOVABLE_TYPES


@dataclass(frozen=True, eq=False)
class UrdfChain:
    """The serial chain ``base_link -> ee_link`` of a :class:`UrdfModel`, base first.

    ``links`` runs from ``base_link`` to ``ee_link``; ``joints`` are the joints between them,
    fixed ones included.
    """

    path: Path
    base_link: str
    ee_link: str
    links: tuple[str, ...]
    joints: tuple[ChainJoint, ...]

    @property
    def moving_joints(self) -> tuple[ChainJoint, ...]:
        """The revolute, continuous and prismatic joints of the chain, base first."""
        return tuple(j for j in self.joints if j.moving)


@dataclass(frozen=True, eq=False)
class UrdfModel:
    """A parsed URDF: names, structure and line numbers from lxml, numbers from yourdfpy.

    ``root`` is the lxml element tree (read-only by convention; mesh checks walk it),
    ``robot`` yourdfpy's ``Robot`` built from that same tree (links with their geometry).
    """

    path: Path
    robot_name: str
    links: tuple[str, ...]
    joints: dict[str, JointInfo]
    root: Any = field(repr=False)
    robot: Any = field(repr=False)
    _parent_joint: dict[str, str] = field(repr=False)

    def chain(self, base_link: str | None, ee_link: str) -> UrdfChain:
        """The serial chain from ``base_link`` (``None``: the root above ``ee_link``) to
        ``ee_link``, or :class:`URDFError` (see the module docstring)."""
        path, links, joints = self.path, self.links, self.joints
        for label, link in (("ee_link", ee_link), ("base_link", base_link)):
            if link is not None and link not in links:
                shown = ", ".join(links[:40]) + (" ..." if len(links) > 40 else "")
                raise URDFError(
                    f"{path}: {label} {link!r} is not a link of this URDF{closest(link, links)}; "
                    f"links: {shown}"
                )
        up_links = [ee_link]
        up_joints: list[str] = []
        current = ee_link
        seen = {ee_link}
        while current != base_link and current in self._parent_joint:
            joint = joints[self._parent_joint[current]]
            current = joint.parent
            if current in seen:
                raise _fail(path, joint.line, f"joint {joint.name!r} closes a cycle of links")
            seen.add(current)
            up_joints.append(joint.name)
            up_links.append(current)
        if base_link is None:
            base_link = current
        elif current != base_link:
            # Is the base below the end-effector?
            probe = base_link
            while probe in self._parent_joint and probe != ee_link:
                probe = joints[self._parent_joint[probe]].parent
            hint = (
                f"; ee_link {ee_link!r} is above base_link {base_link!r} in the tree (swapped?)"
                if probe == ee_link
                else f"; ee_link {ee_link!r} hangs below root link {current!r}, not below "
                f"{base_link!r}"
            )
            raise URDFError(
                f"{path}: no serial chain from base_link {base_link!r} to ee_link {ee_link!r}: "
                f"the links are not connected{hint}"
            )
        values = {j.name: j for j in self.robot.joints}
        chain: list[ChainJoint] = []
        for name in reversed(up_joints):
            info = joints[name]
            what = f"joint {name!r} ({info.type}, in the arm chain)"
            if info.type in ("floating", "planar"):
                raise _fail(
                    path, info.line, f"{what}: {info.type} joints cannot be part of an arm chain"
                )
            if info.mimic is not None and info.type != "fixed":
                raise _fail(
                    path,
                    info.line,
                    f"{what}: mimics joint {info.mimic!r}; mimic joints in the arm chain "
                    "are not supported",
                )
            value = values[name]
            origin = np.eye(4) if value.origin is None else np.asarray(value.origin, np.float64)
            axis = np.asarray(value.axis, dtype=np.float64)
            if info.type in MOVABLE_TYPES:
                length = np.linalg.norm(axis)
                if not np.isfinite(length):  # finite numbers whose length overflows
                    axis = axis / np.abs(axis).max()
                    length = np.linalg.norm(axis)
                axis = axis / length
            if origin.shape != (4, 4) or not np.isfinite(origin).all():
                raise _fail(path, info.line, f"joint {name!r} <origin>: not a finite transform")
            chain.append(ChainJoint(info, origin, axis))
        return UrdfChain(path, base_link, ee_link, tuple(up_links[::-1]), tuple(chain))


# ---------------------------------------------------------------------------------- loading
_CACHE: OrderedDict[tuple[str, str], UrdfModel] = OrderedDict()
_CACHE_SIZE = 32
_LOCK = threading.Lock()


def load_urdf(path: str | Path) -> UrdfModel:
    """The :class:`UrdfModel` of the file at ``path``, or :class:`URDFError`.

    Cached by path and content (a rewritten file is parsed again); the model is immutable.
    """
    path = Path(path)
    data = _read(path)
    key = (str(path), hashlib.sha256(data).hexdigest())
    with _LOCK:
        model = _CACHE.get(key)
        if model is not None:
            _CACHE.move_to_end(key)
            return model
    model = _build(path, data)
    with _LOCK:
        _CACHE[key] = model
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return model


def _read(path: Path) -> bytes:
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise URDFError(f"{path}: URDF file not found") from None
    except IsADirectoryError:
        raise URDFError(f"{path}: is a directory, expected a URDF file") from None
    except OSError as exc:
        raise URDFError(f"{path}: cannot read the URDF ({exc.strerror})") from None
    if not data.strip():
        raise URDFError(f"{path}: file is empty (expected a URDF <robot> document)")
    return data


def _build(path: Path, data: bytes) -> UrdfModel:
    import yourdfpy

    root = _parse_xml(path, data)
    links, joints, parent_joint = _parse_structure(path, root)
    try:
        robot = yourdfpy.URDF._parse_robot(xml_element=root)
    except Exception as exc:  # yourdfpy raises whatever its parser hits
        raise URDFError(
            f"{path}: yourdfpy could not load the URDF ({type(exc).__name__}: {exc})"
        ) from None
    return UrdfModel(
        path=path,
        robot_name=str(root.get("name") or ""),
        links=tuple(links),
        joints=joints,
        root=root,
        robot=robot,
        _parent_joint=parent_joint,
    )


def _fail(path: Path, line: int | None, message: str) -> URDFError:
    return URDFError(f"{path}:{line}: {message}" if line else f"{path}: {message}")


def source_line(element: Any) -> int | None:
    """The line of an lxml element in its file, or ``None``."""
    line = getattr(element, "sourceline", None)
    return int(line) if isinstance(line, int) and line > 0 else None


def _numbers(path: Path, element: Any, attr: str, default: str, n: int, what: str) -> np.ndarray:
    text = element.get(attr, default)
    try:
        values = [float(v) for v in str(text).split()]
    except ValueError:
        raise _fail(
            path, source_line(element), f"{what}: {attr}={text!r} is not {n} numbers"
        ) from None
    if len(values) != n:
        raise _fail(
            path,
            source_line(element),
            f"{what}: {attr}={text!r} has {len(values)} numbers, expected {n}",
        )
    if not all(math.isfinite(v) for v in values):
        raise _fail(path, source_line(element), f"{what}: {attr}={text!r} must be finite numbers")
    return np.array(values, dtype=np.float64)


def _limit_value(path: Path, element: Any, attr: str, what: str) -> float:
    text = element.get(attr)
    if text is None:
        return math.nan
    try:
        return float(text)
    except ValueError:
        raise _fail(
            path, source_line(element), f"{what}: {attr}={text!r} is not a number"
        ) from None


def _children(root: Any, tag: str) -> list[Any]:
    return [el for el in root if isinstance(el.tag, str) and el.tag == tag]


def _parse_xml(path: Path, data: bytes) -> Any:
    from lxml import etree

    parser = etree.XMLParser(
        resolve_entities=False, no_network=True, remove_comments=True, huge_tree=False
    )
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        line = exc.lineno if isinstance(exc.lineno, int) and exc.lineno > 0 else None
        msg = getattr(exc, "msg", None) or str(exc)
        raise _fail(path, line, f"malformed XML: {msg}") from None
    except (etree.LxmlError, ValueError) as exc:
        raise URDFError(f"{path}: malformed XML: {exc}") from None
    if root is None:
        raise URDFError(f"{path}: malformed XML: no root element")
    if root.tag != "robot":
        raise _fail(path, source_line(root), f"root element is <{root.tag}>, expected <robot>")
    return root


def _parse_links(path: Path, root: Any) -> tuple[list[str], dict[str, int | None]]:
    links: list[str] = []
    link_lines: dict[str, int | None] = {}
    for el in _children(root, "link"):
        name = el.get("name")
        if not name:
            raise _fail(path, source_line(el), "<link> without a 'name' attribute")
        if name in link_lines:
            first = link_lines[name]
            raise _fail(
                path,
                source_line(el),
                f"duplicate link name {name!r}"
                + (f" (first defined on line {first})" if first else ""),
            )
        link_lines[name] = source_line(el)
        links.append(name)
    if not links:
        raise _fail(path, source_line(root), "the <robot> has no <link> elements")
    return links, link_lines


def _parse_structure(
    path: Path, root: Any
) -> tuple[list[str], dict[str, JointInfo], dict[str, str]]:
    """Links, joints by name, and the parent joint of each child link."""
    links, link_lines = _parse_links(path, root)
    joints: dict[str, JointInfo] = {}
    parent_joint: dict[str, str] = {}
    for el in _children(root, "joint"):
        name = el.get("name")
        line = source_line(el)
        if not name:
            raise _fail(path, line, "<joint> without a 'name' attribute")
        if name in joints:
            first = joints[name].line
            raise _fail(
                path,
                line,
                f"duplicate joint name {name!r}"
                + (f" (first defined on line {first})" if first else ""),
            )
        what = f"joint {name!r}"
        kind = el.get("type")
        if kind not in JOINT_TYPES:
            hint = closest(kind, JOINT_TYPES) if kind else ""
            raise _fail(
                path,
                line,
                f"{what}: type {kind!r} is not one of {', '.join(JOINT_TYPES)}{hint}",
            )
        ends = _joint_ends(path, el, what, links, link_lines)
        if ends["child"] in parent_joint:
            other = joints[parent_joint[ends["child"]]]
            raise _fail(
                path,
                line,
                f"{what}: link {ends['child']!r} already has parent joint {other.name!r}"
                + (f" (line {other.line})" if other.line else "")
                + "; a URDF must be a tree",
            )
        for origin in _children(el, "origin"):
            _numbers(path, origin, "xyz", "0 0 0", 3, f"{what} <origin>")
            _numbers(path, origin, "rpy", "0 0 0", 3, f"{what} <origin>")
        if kind in MOVABLE_TYPES:
            for axis in _children(el, "axis"):
                xyz = _numbers(path, axis, "xyz", "1 0 0", 3, f"{what} <axis>")
                if float(np.linalg.norm(xyz)) < 1e-9:
                    raise _fail(path, source_line(axis), f"{what} <axis>: xyz has zero length")
        lower = upper = math.nan
        limit_els = _children(el, "limit")
        if limit_els:
            lower = _limit_value(path, limit_els[0], "lower", f"{what} <limit>")
            upper = _limit_value(path, limit_els[0], "upper", f"{what} <limit>")
        mimic_els = _children(el, "mimic")
        multiplier, offset = (
            (
                float(_numbers(path, mimic_els[0], attr, default, 1, f"{what} <mimic>")[0])
                for attr, default in (("multiplier", "1"), ("offset", "0"))
            )
            if mimic_els
            else (1.0, 0.0)
        )
        joints[name] = JointInfo(
            name=name,
            type=str(kind),
            parent=ends["parent"],
            child=ends["child"],
            line=line,
            lower=lower,
            upper=upper,
            has_limit=bool(limit_els),
            mimic=(mimic_els[0].get("joint") or "?") if mimic_els else None,
            mimic_multiplier=multiplier,
            mimic_offset=offset,
        )
        parent_joint[ends["child"]] = name
    return links, joints, parent_joint


def _joint_ends(
    path: Path, el: Any, what: str, links: Sequence[str], link_lines: dict[str, int | None]
) -> dict[str, str]:
    ends: dict[str, str] = {}
    for tag in ("parent", "child"):
        found = _children(el, tag)
        if len(found) != 1 or not found[0].get("link"):
            raise _fail(
                path,
                source_line(el),
                f"{what}: expected exactly one <{tag} link=...>, found {len(found)}",
            )
        link = found[0].get("link")
        if link not in link_lines:
            raise _fail(
                path,
                source_line(found[0]),
                f"{what}: {tag} link {link!r} is not defined{closest(link, links)}",
            )
        ends[tag] = link
    return ends
