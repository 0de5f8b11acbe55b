"""Check that a URDF describes a usable arm, before it goes into the registry.

:func:`validate_urdf` parses the file with lxml (to know line numbers), checks its structure, loads
it with yourdfpy and runs forward kinematics (numpy, vectorized) over random joint samples. It
returns a frozen :class:`UrdfReport` or raises :class:`~xembody.errors.URDFError` as
``path:line: message`` (``path: message`` where no line applies).

Failures: unreadable or empty file; malformed XML; a root that is not ``<robot>``; links or joints
without a name, duplicate link or joint names; joints with an unknown type, a missing or unknown
parent/child link, a link with two parents, cycles; malformed ``origin``/``axis`` numbers; unknown
base/end-effector links (with the closest names suggested); no serial chain from the base link down
to the end-effector link; floating, planar or mimic joints in that chain; zero DoF; revolute or
prismatic joints of the chain with a missing, non-finite, inverted or empty ``<limit>``.

Warnings (the report carries them; nothing fails): continuous joints, which get the limits
:data:`CONTINUOUS_LIMITS` = [-2 pi, 2 pi] (room for a recorded angle to wind past +-pi); mesh files
that do not exist (kinematics need no meshes); fewer than 6 DoF.

**Action mask.** The 6x``dof`` geometric Jacobian of the TCP in the canonical base frame is
computed at up to :data:`JACOBIAN_SAMPLES` random configurations in the pose of the common
tabletop tasks: TCP approach axis (z) within 45 deg of straight down and TCP in front of the base
(canonical x > 0); all samples when fewer than 8 are in that pose. Its generic rank ``r`` (the
largest rank seen) is how many of the six Cartesian deltas the arm can realise independently. With
``r == 6`` every dim is realisable. With ``r < 6`` the ``6 - r`` directions the arm cannot move in
are the left null space of the Jacobian; ``M = sum N N^T`` over the samples (``N`` the orthonormal
null-space basis) measures how much each canonical axis lies in it, and the ``6 - r`` rotation dims
(droll, dpitch, dyaw) with the largest diagonal of ``M`` are masked out (translation is kept while
``r >= 3``; below that, every rotation and the ``3 - r`` weakest translations are masked). E.g. a
5-DoF SO-101 grasping top-down in front of its base loses ``droll``: it can pitch its wrist and
turn about the tool axis but cannot tilt the tool sideways (about the arm's own radial axis). The gripper dim is realisable
here; the registration masks it when the robot has no gripper.

**Reach** is the largest distance from the canonical base origin to the TCP
(``T_canonical_urdfbase @ FK(q) @ T_ee_tcp``) over :data:`REACH_SAMPLES` uniform random joint
samples within the limits, so it slightly underestimates the true maximum.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from xembody.errors import URDFError, closest
from xembody.robots.config import ACTION_DIMS
from xembody.robots.transforms import IDENTITY, Transform

#: Limits given to continuous joints (radians).
CONTINUOUS_LIMITS: tuple[float, float] = (-2.0 * math.pi, 2.0 * math.pi)
JOINT_TYPES: tuple[str, ...] = (
    "revolute",
    "continuous",
    "prismatic",
    "fixed",
    "floating",
    "planar",
)
MOVABLE_TYPES: tuple[str, ...] = ("revolute", "continuous", "prismatic")
REACH_SAMPLES = 4096
JACOBIAN_SAMPLES = 48
_RANK_TOL = 1e-9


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
    mimic: str | None = None


@dataclass(frozen=True)
class UrdfReport:
    """What :func:`validate_urdf` found.

    ``chain_links`` runs from ``base_link`` to ``ee_link``; ``joint_names`` / ``joint_types`` /
    ``joint_limits`` are the chain's actuated joints in order from the base (limits in rad or m);
    ``action_mask`` has one bool per common action dim (``ACTION_DIMS``); ``reach`` is in metres.
    ``joints`` holds every joint of the file (for gripper joints outside the chain).
    """

    path: Path
    robot_name: str
    base_link: str
    ee_link: str
    chain_links: tuple[str, ...]
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    joint_limits: tuple[tuple[float, float], ...]
    jacobian_rank: int
    action_mask: tuple[bool, ...]
    reach: float
    links: tuple[str, ...]
    joints: tuple[JointInfo, ...]
    warnings: tuple[str, ...] = ()

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    def joint(self, name: str) -> JointInfo:
        """The joint called ``name`` (any joint of the file), or :class:`URDFError`."""
        for j in self.joints:
            if j.name == name:
                return j
        raise URDFError(
            f"{self.path}: no joint named {name!r}{closest(name, [j.name for j in self.joints])}"
        )

    def summary_lines(self) -> list[str]:
        """A readable multi-line summary (chain, joints, DoF, reach, action dims, warnings)."""
        lines = [
            f"URDF        {self.path} (robot {self.robot_name!r})",
            f"chain       {' -> '.join(self.chain_links)}",
            f"DoF         {self.dof} (Jacobian rank {self.jacobian_rank})",
        ]
        for name, kind, (lo, hi) in zip(
            self.joint_names, self.joint_types, self.joint_limits, strict=True
        ):
            unit = "m" if kind == "prismatic" else "rad"
            lines.append(f"  joint     {name:<24} {kind:<10} [{lo:+.4f}, {hi:+.4f}] {unit}")
        lines.append(f"reach       {self.reach:.3f} m (max over {REACH_SAMPLES} random samples)")
        dims = " ".join(
            d if m else f"({d})" for d, m in zip(ACTION_DIMS, self.action_mask, strict=True)
        )
        lines.append(f"action dims {dims}   (parenthesized: not realisable)")
        lines.extend(f"warning     {w}" for w in self.warnings)
        return lines


# ---------------------------------------------------------------------------------- parsing
def _fail(path: Path, line: int | None, message: str) -> URDFError:
    return URDFError(f"{path}:{line}: {message}" if line else f"{path}: {message}")


def _line(element: Any) -> int | None:
    line = getattr(element, "sourceline", None)
    return int(line) if isinstance(line, int) and line > 0 else None


def _numbers(path: Path, element: Any, attr: str, default: str, n: int, what: str) -> np.ndarray:
    text = element.get(attr, default)
    try:
        values = [float(v) for v in str(text).split()]
    except ValueError:
        raise _fail(path, _line(element), f"{what}: {attr}={text!r} is not {n} numbers") from None
    if len(values) != n:
        raise _fail(
            path, _line(element), f"{what}: {attr}={text!r} has {len(values)} numbers, expected {n}"
        )
    if not all(math.isfinite(v) for v in values):
        raise _fail(path, _line(element), f"{what}: {attr}={text!r} must be finite numbers")
    return np.array(values, dtype=np.float64)


def _limit_value(path: Path, element: Any, attr: str, what: str) -> float:
    text = element.get(attr)
    if text is None:
        return math.nan
    try:
        return float(text)
    except ValueError:
        raise _fail(path, _line(element), f"{what}: {attr}={text!r} is not a number") from None


def _children(root: Any, tag: str) -> list[Any]:
    return [el for el in root if isinstance(el.tag, str) and el.tag == tag]


def _parse_xml(path: Path) -> tuple[bytes, Any]:
    from lxml import etree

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
        raise _fail(path, _line(root), f"root element is <{root.tag}>, expected <robot>")
    return data, root


def _parse_structure(
    path: Path, root: Any
) -> tuple[list[str], dict[str, JointInfo], dict[str, str], dict[str, Any]]:
    """Links, joints by name, the parent joint of each child link, and the joint elements."""
    links: list[str] = []
    link_lines: dict[str, int | None] = {}
    for el in _children(root, "link"):
        name = el.get("name")
        if not name:
            raise _fail(path, _line(el), "<link> without a 'name' attribute")
        if name in link_lines:
            first = link_lines[name]
            raise _fail(
                path,
                _line(el),
                f"duplicate link name {name!r}"
                + (f" (first defined on line {first})" if first else ""),
            )
        link_lines[name] = _line(el)
        links.append(name)
    if not links:
        raise _fail(path, _line(root), "the <robot> has no <link> elements")
    joints: dict[str, JointInfo] = {}
    elements: dict[str, Any] = {}
    parent_joint: dict[str, str] = {}
    for el in _children(root, "joint"):
        name = el.get("name")
        line = _line(el)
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
        ends: dict[str, str] = {}
        for tag in ("parent", "child"):
            found = _children(el, tag)
            if len(found) != 1 or not found[0].get("link"):
                raise _fail(
                    path, line, f"{what}: expected exactly one <{tag} link=...>, found {len(found)}"
                )
            link = found[0].get("link")
            if link not in link_lines:
                raise _fail(
                    path,
                    _line(found[0]),
                    f"{what}: {tag} link {link!r} is not defined{closest(link, links)}",
                )
            ends[tag] = link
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
                    raise _fail(path, _line(axis), f"{what} <axis>: xyz has zero length")
        lower = upper = math.nan
        limit_els = _children(el, "limit")
        if limit_els:
            lower = _limit_value(path, limit_els[0], "lower", f"{what} <limit>")
            upper = _limit_value(path, limit_els[0], "upper", f"{what} <limit>")
        mimic_els = _children(el, "mimic")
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
        )
        elements[name] = el
        parent_joint[ends["child"]] = name
    return links, joints, parent_joint, elements


def _chain(
    path: Path,
    links: Sequence[str],
    joints: dict[str, JointInfo],
    parent_joint: dict[str, str],
    base_link: str | None,
    ee_link: str,
) -> tuple[str, list[str], list[str]]:
    """The base link, the links from base to ee, and the joints between them (base first)."""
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
    while current != base_link and current in parent_joint:
        joint = joints[parent_joint[current]]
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
        while probe in parent_joint and probe != ee_link:
            probe = joints[parent_joint[probe]].parent
        hint = (
            f"; ee_link {ee_link!r} is above base_link {base_link!r} in the tree (swapped?)"
            if probe == ee_link
            else f"; ee_link {ee_link!r} hangs below root link {current!r}, not below {base_link!r}"
        )
        raise URDFError(
            f"{path}: no serial chain from base_link {base_link!r} to ee_link {ee_link!r}: "
            f"the links are not connected{hint}"
        )
    return base_link, up_links[::-1], up_joints[::-1]


# ------------------------------------------------------------------------------ kinematics
def _axis_rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues: rotations ``(N, 3, 3)`` by ``angle  # (N,)`` about unit ``axis  # (3,)``."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    s = np.sin(angle)[:, None, None]
    c = np.cos(angle)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


@dataclass(frozen=True)
class _ChainModel:
    origins: tuple[np.ndarray, ...]  # (4, 4) T_parent_joint per chain joint (fixed ones too)
    types: tuple[str, ...]
    axes: tuple[np.ndarray, ...]  # (3,) unit axis in the joint frame

    def fk(
        self, q: np.ndarray, T_canonical_urdfbase: np.ndarray, T_ee_tcp: np.ndarray
    ) -> tuple[np.ndarray, list[np.ndarray]]:
        """``T_canonical_tcp  # (N, 4, 4)`` and each actuated joint's frame ``(N, 4, 4)``."""
        n = q.shape[0]
        T = np.broadcast_to(T_canonical_urdfbase, (n, 4, 4)).copy()
        frames: list[np.ndarray] = []
        k = 0
        for origin, kind, axis in zip(self.origins, self.types, self.axes, strict=True):
            T = T @ origin
            if kind == "fixed":
                continue
            frames.append(T.copy())
            motion = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
            if kind == "prismatic":
                motion[:, :3, 3] = q[:, k, None] * axis
            else:
                motion[:, :3, :3] = _axis_rotation(axis, q[:, k])
            T = T @ motion
            k += 1
        return T @ T_ee_tcp, frames

    def jacobian(
        self, q: np.ndarray, T_canonical_urdfbase: np.ndarray, T_ee_tcp: np.ndarray
    ) -> np.ndarray:
        """Geometric TCP Jacobians ``(N, 6, dof)``: rows vx vy vz wx wy wz, canonical frame."""
        T_tcp, frames = self.fk(q, T_canonical_urdfbase, T_ee_tcp)
        p_tcp = T_tcp[:, :3, 3]
        moving = [(k, a) for k, a in zip(self.types, self.axes, strict=True) if k != "fixed"]
        J = np.zeros((q.shape[0], 6, len(moving)))
        for i, ((kind, axis), frame) in enumerate(zip(moving, frames, strict=True)):
            z = frame[:, :3, :3] @ axis
            if kind == "prismatic":
                J[:, :3, i] = z
            else:
                J[:, :3, i] = np.cross(z, p_tcp - frame[:, :3, 3])
                J[:, 3:, i] = z
        return J


def _load_with_yourdfpy(path: Path, data: bytes, chain_joints: Sequence[str]) -> _ChainModel:
    import yourdfpy

    try:
        model = yourdfpy.URDF.load(
            io.BytesIO(data),
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
        )
        joint_map = model.joint_map
        origins, types, axes = [], [], []
        for name in chain_joints:
            joint = joint_map[name]
            origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, float)
            axis = np.asarray(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), float)
            if joint.type != "fixed":
                axis = axis / np.linalg.norm(axis)
            origins.append(origin)
            types.append(str(joint.type))
            axes.append(axis)
    except Exception as exc:  # yourdfpy raises whatever its parser hits
        raise URDFError(
            f"{path}: yourdfpy could not load the URDF ({type(exc).__name__}: {exc})"
        ) from None
    if not all(o.shape == (4, 4) and np.isfinite(o).all() for o in origins):
        raise URDFError(f"{path}: a joint <origin> of the chain is not a finite rigid transform")
    return _ChainModel(tuple(origins), tuple(types), tuple(axes))


def _action_mask(J: np.ndarray) -> tuple[int, tuple[bool, ...]]:
    """Generic rank of ``J  # (N, 6, dof)`` and the 7-D action mask (see module docstring)."""
    U, S, _ = np.linalg.svd(J, full_matrices=True)  # U (N, 6, 6), S (N, min(6, dof))
    tol = _RANK_TOL * np.maximum(S[:, :1], 1.0)
    ranks = (tol < S).sum(axis=1)
    rank = int(ranks.max())
    mask = [True] * 7
    if rank >= 6:
        return rank, tuple(mask)
    weight = np.zeros(6)
    for u, r in zip(U, ranks, strict=True):
        if r == rank:
            null = u[:, rank:]  # (6, 6 - rank) orthonormal left null space
            weight += (null**2).sum(axis=1)
    lost = 6 - rank
    rot_order = [3 + int(i) for i in np.argsort(-weight[3:], kind="stable")]
    trans_order = [int(i) for i in np.argsort(-weight[:3], kind="stable")]
    masked = rot_order[:lost] if lost <= 3 else rot_order + trans_order[: lost - 3]
    for i in masked:
        mask[i] = False
    return rank, tuple(mask)


# ----------------------------------------------------------------------------------- meshes
def resolve_mesh_uri(uri: str, urdf_dir: Path) -> Path | None:
    """The file a ``<mesh filename=...>`` refers to, or ``None`` if it cannot be found.

    ``package://PKG/REST`` is looked up in the URDF's ancestor directories (a directory named
    ``PKG``, or one containing ``PKG/``) and in ``$ROS_PACKAGE_PATH``; ``file://`` and plain paths
    are taken as they are, relative ones against the URDF's directory.
    """
    if uri.startswith("package://"):
        pkg, _, rest = uri[len("package://") :].partition("/")
        roots = [urdf_dir, *urdf_dir.parents]
        candidates: list[Path] = []
        for anc in roots:
            if anc.name == pkg:
                candidates.append(anc / rest)
            candidates.append(anc / pkg / rest)
        for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
            if entry:
                candidates.append(Path(entry) / pkg / rest)
        return next((c for c in candidates if c.is_file()), None)
    if "://" in uri and not uri.startswith("file://"):
        return None
    plain = Path(uri[len("file://") :] if uri.startswith("file://") else uri)
    full = plain if plain.is_absolute() else urdf_dir / plain
    return full if full.is_file() else None


def _mesh_warnings(path: Path, root: Any) -> list[str]:
    missing: list[str] = []
    for el in root.iter("mesh"):
        uri = el.get("filename")
        if not uri:
            continue
        try:
            found = resolve_mesh_uri(uri, path.resolve().parent)
        except (OSError, ValueError):
            found = None
        if found is None:
            line = _line(el)
            missing.append(f"{uri} (line {line})" if line else uri)
    if not missing:
        return []
    shown = "; ".join(missing[:3]) + (f"; and {len(missing) - 3} more" if len(missing) > 3 else "")
    return [f"{len(missing)} mesh file(s) not found (kinematics need no meshes): {shown}"]


# --------------------------------------------------------------------------------- public
def validate_urdf(
    path: str | os.PathLike[str],
    *,
    base_link: str | None = None,
    ee_link: str,
    T_canonical_urdfbase: Transform = IDENTITY,
    T_ee_tcp: Transform = IDENTITY,
    seed: int = 0,
) -> UrdfReport:
    """Validate ``path`` as an arm from ``base_link`` (default: the root above ``ee_link``) to
    ``ee_link``; see the module docstring for every check. Raises :class:`URDFError`."""
    path = Path(path)
    if not isinstance(ee_link, str) or not ee_link:
        raise URDFError(f"{path}: ee_link: expected a link name, found {ee_link!r}")
    data, root = _parse_xml(path)
    links, joints, parent_joint, _ = _parse_structure(path, root)
    base, chain_links, chain_joints = _chain(path, links, joints, parent_joint, base_link, ee_link)
    warnings: list[str] = []
    names: list[str] = []
    kinds: list[str] = []
    limits: list[tuple[float, float]] = []
    for jname in chain_joints:
        j = joints[jname]
        what = f"joint {j.name!r} ({j.type}, in the arm chain)"
        if j.type in ("floating", "planar"):
            raise _fail(path, j.line, f"{what}: {j.type} joints cannot be part of an arm chain")
        if j.type == "fixed":
            continue
        if j.mimic is not None:
            raise _fail(
                path,
                j.line,
                f"{what}: mimics joint {j.mimic!r}; mimic joints in the arm chain "
                "are not supported",
            )
        if j.type == "continuous":
            lo, hi = CONTINUOUS_LIMITS
            warnings.append(
                f"joint {j.name!r} is continuous: given limits [-2pi, 2pi] = [{lo:.4f}, {hi:.4f}] rad"
            )
        else:
            lo, hi = j.lower, j.upper
            if not j.has_limit:
                raise _fail(path, j.line, f"{what}: missing <limit lower=... upper=...>")
            for label, v in (("lower", lo), ("upper", hi)):
                if math.isnan(v):
                    raise _fail(
                        path,
                        j.line,
                        f"{what}: <limit> {label} is missing or NaN (expected a finite number)",
                    )
                if not math.isfinite(v):
                    raise _fail(path, j.line, f"{what}: <limit> {label}={v} is not finite")
            if lo > hi:
                raise _fail(path, j.line, f"{what}: inverted limits, lower {lo:g} > upper {hi:g}")
            if lo == hi:
                raise _fail(
                    path, j.line, f"{what}: lower == upper == {lo:g}, the joint cannot move"
                )
        names.append(j.name)
        kinds.append(j.type)
        limits.append((float(lo), float(hi)))
    if not names:
        raise URDFError(
            f"{path}: zero DoF: no revolute, continuous or prismatic joint between base_link "
            f"{base!r} and ee_link {ee_link!r} (chain: {' -> '.join(chain_links)})"
        )
    model = _load_with_yourdfpy(path, data, chain_joints)
    rng = np.random.default_rng(seed)
    lo_arr = np.array(
        [
            max(lo, -math.pi) if k == "continuous" else lo
            for (lo, _), k in zip(limits, kinds, strict=True)
        ]
    )
    hi_arr = np.array(
        [
            min(hi, math.pi) if k == "continuous" else hi
            for (_, hi), k in zip(limits, kinds, strict=True)
        ]
    )
    q = rng.uniform(lo_arr, hi_arr, size=(REACH_SAMPLES, len(names)))
    Tb, Te = T_canonical_urdfbase.matrix, T_ee_tcp.matrix
    T_tcp, _ = model.fk(q, Tb, Te)
    reach = float(np.linalg.norm(T_tcp[:, :3, 3], axis=1).max())
    approach = T_tcp[:, :3, 2]  # TCP z axis in the canonical frame, (N, 3)
    top_down = (approach[:, 2] < -math.cos(math.radians(45.0))) & (T_tcp[:, 0, 3] > 0.0)
    q_ref = q[top_down][:JACOBIAN_SAMPLES]
    if len(q_ref) < 8:
        q_ref = q[:JACOBIAN_SAMPLES]
    rank, mask = _action_mask(model.jacobian(q_ref, Tb, Te))
    if rank < 6:
        lost = [d for d, m in zip(ACTION_DIMS, mask, strict=True) if not m]
        warnings.append(
            f"{len(names)}-DoF arm (Jacobian rank {rank} < 6): {6 - rank} Cartesian delta(s) "
            f"cannot be realised independently; masked out: {', '.join(lost)}"
        )
    if reach < 1e-3:
        warnings.append(f"reach is {reach:.4f} m: the TCP barely moves")
    warnings.extend(_mesh_warnings(path, root))
    return UrdfReport(
        path=path,
        robot_name=str(root.get("name") or ""),
        base_link=base,
        ee_link=ee_link,
        chain_links=tuple(chain_links),
        joint_names=tuple(names),
        joint_types=tuple(kinds),
        joint_limits=tuple(limits),
        jacobian_rank=rank,
        action_mask=mask,
        reach=reach,
        links=tuple(links),
        joints=tuple(joints.values()),
        warnings=tuple(warnings),
    )


__all__ = [
    "CONTINUOUS_LIMITS",
    "JointInfo",
    "UrdfReport",
    "resolve_mesh_uri",
    "validate_urdf",
]
