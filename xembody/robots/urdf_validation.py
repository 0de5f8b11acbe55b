"""Check that a URDF describes a usable arm, before it goes into the registry.

:func:`validate_urdf` loads the one URDF model (:func:`~xembody.robots.urdf_model.load_urdf`:
lxml for line numbers, yourdfpy for the float64 numbers), takes its serial chain, checks the
chain's joint limits, and runs the chain's forward kinematics and Jacobian
(:class:`~xembody.robots.kinematics.FoldedChain`, the same code as
:class:`~xembody.robots.kinematics.Kinematics`) over random joint samples for the reach and the
action mask. It returns a frozen :class:`UrdfReport` or raises :class:`~xembody.errors.URDFError`
as ``path:line: message`` (``path: message`` where no line applies).

Failures: everything :mod:`xembody.robots.urdf_model` rejects (unreadable, empty or malformed
file, a root that is not ``<robot>``, nameless or duplicate links and joints, unknown joint types
or links, a link with two parents, cycles, malformed ``origin``/``axis``/``limit`` numbers, unknown
base/end-effector links with the closest names suggested, no serial chain from the base link down
to the end-effector link, floating, planar or mimic joints in that chain); zero DoF; revolute or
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

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xembody.errors import URDFError, closest
from xembody.robots.config import ACTION_DIMS
from xembody.robots.kinematics import FoldedChain
from xembody.robots.transforms import IDENTITY, Transform
from xembody.robots.urdf_model import (
    JOINT_TYPES,
    MOVABLE_TYPES,
    JointInfo,
    UrdfModel,
    load_urdf,
    source_line,
)

#: Limits given to continuous joints (radians).
CONTINUOUS_LIMITS: tuple[float, float] = (-2.0 * math.pi, 2.0 * math.pi)
REACH_SAMPLES = 4096
JACOBIAN_SAMPLES = 48
_RANK_TOL = 1e-9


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


# ------------------------------------------------------------------------------ kinematics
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


def _checked_limits(path: Path, j: JointInfo) -> tuple[float, float]:
    """``(lower, upper)`` of a revolute or prismatic chain joint, or :class:`URDFError`."""
    what = f"joint {j.name!r} ({j.type}, in the arm chain)"

    def fail(message: str) -> URDFError:
        return URDFError(f"{path}:{j.line}: {message}" if j.line else f"{path}: {message}")

    lo, hi = j.lower, j.upper
    if not j.has_limit:
        raise fail(f"{what}: missing <limit lower=... upper=...>")
    for label, v in (("lower", lo), ("upper", hi)):
        if math.isnan(v):
            raise fail(f"{what}: <limit> {label} is missing or NaN (expected a finite number)")
        if not math.isfinite(v):
            raise fail(f"{what}: <limit> {label}={v} is not finite")
    if lo > hi:
        raise fail(f"{what}: inverted limits, lower {lo:g} > upper {hi:g}")
    if lo == hi:
        raise fail(f"{what}: lower == upper == {lo:g}, the joint cannot move")
    return lo, hi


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


def _mesh_warnings(model: UrdfModel) -> list[str]:
    path = model.path
    missing: list[str] = []
    for el in model.root.iter("mesh"):
        uri = el.get("filename")
        if not uri:
            continue
        try:
            found = resolve_mesh_uri(uri, path.resolve().parent)
        except (OSError, ValueError):
            found = None
        if found is None:
            line = source_line(el)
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
    model = load_urdf(path)
    chain = model.chain(base_link, ee_link)
    warnings: list[str] = []
    limits: list[tuple[float, float]] = []
    moving = chain.moving_joints
    for joint in moving:
        j = joint.info
        if j.type == "continuous":
            lo, hi = CONTINUOUS_LIMITS
            warnings.append(
                f"joint {j.name!r} is continuous: given limits [-2pi, 2pi] = [{lo:.4f}, {hi:.4f}] rad"
            )
        else:
            lo, hi = _checked_limits(path, j)
        limits.append((float(lo), float(hi)))
    if not moving:
        raise URDFError(
            f"{path}: zero DoF: no revolute, continuous or prismatic joint between base_link "
            f"{chain.base_link!r} and ee_link {ee_link!r} (chain: {' -> '.join(chain.links)})"
        )
    kinds = [j.type for j in moving]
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
    q = rng.uniform(lo_arr, hi_arr, size=(REACH_SAMPLES, len(moving)))
    folded = FoldedChain.of(chain, T_canonical_urdfbase.matrix, T_ee_tcp.matrix)
    T_tcp = folded.fk(np.ascontiguousarray(q.T))
    reach = float(np.linalg.norm(T_tcp[:, :3, 3], axis=1).max())
    approach = T_tcp[:, :3, 2]  # TCP z axis in the canonical frame, (N, 3)
    top_down = (approach[:, 2] < -math.cos(math.radians(45.0))) & (T_tcp[:, 0, 3] > 0.0)
    q_ref = q[top_down][:JACOBIAN_SAMPLES]
    if len(q_ref) < 8:
        q_ref = q[:JACOBIAN_SAMPLES]
    J, _ = folded.fk_and_jacobian(np.ascontiguousarray(q_ref.T))
    rank, mask = _action_mask(J)
    if rank < 6:
        lost = [d for d, m in zip(ACTION_DIMS, mask, strict=True) if not m]
        warnings.append(
            f"{len(moving)}-DoF arm (Jacobian rank {rank} < 6): {6 - rank} Cartesian delta(s) "
            f"cannot be realised independently; masked out: {', '.join(lost)}"
        )
    if reach < 1e-3:
        warnings.append(f"reach is {reach:.4f} m: the TCP barely moves")
    warnings.extend(_mesh_warnings(model))
    return UrdfReport(
        path=path,
        robot_name=model.robot_name,
        base_link=chain.base_link,
        ee_link=ee_link,
        chain_links=chain.links,
        joint_names=tuple(j.name for j in moving),
        joint_types=tuple(kinds),
        joint_limits=tuple(limits),
        jacobian_rank=rank,
        action_mask=mask,
        reach=reach,
        links=model.links,
        joints=tuple(model.joints.values()),
        warnings=tuple(warnings),
    )


__all__ = [
    "CONTINUOUS_LIMITS",
    "JOINT_TYPES",
    "MOVABLE_TYPES",
    "JointInfo",
    "UrdfReport",
    "resolve_mesh_uri",
    "validate_urdf",
]
