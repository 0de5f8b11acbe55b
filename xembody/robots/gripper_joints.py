"""The joints of a URDF's own gripper: the ones that drive a jaw and the ones that follow by ``<mimic>``.

A gripper is registered by its joints (``--gripper-joints``), the first one's closed and open
positions (``--gripper-qpos``, else its limits: the one nearer zero is closed). :func:`gripper_joints`
completes them from the URDF:

- a joint that mimics a gripper joint (``<mimic joint multiplier offset>``, directly or through
  another follower) is a gripper joint too, listed or not (Panda's ``panda_finger_joint2`` follows
  ``panda_finger_joint1``): it *follows*, at ``multiplier * leader + offset``, and has no motor of
  its own;
- every other listed joint *drives* a jaw of its own (independently actuated fingers), from the
  limit nearer zero (closed) to the other.

Each joint gets its closed and open position (a follower's from its leader's through the mimic),
and a follower whose mimic puts it outside its own ``<limit>`` is refused, naming the line: such a
gripper cannot open in the simulator (the equality that couples it fights the joint's limit).
The registry stores every joint's pair as ``gripper.joint_qpos``
(:class:`~xembody.robots.config.GripperConfig`); the simulator couples each follower to its
leader by an equality constraint (:mod:`xembody.sim.urdf_mjcf`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from xembody.errors import ConfigError, URDFError
from xembody.robots.urdf_model import MOVABLE_TYPES, JointInfo

__all__ = ["LIMIT_TOL", "GripperJoint", "gripper_joints"]

#: How far (rad or m) a follower's mimicked position may lie outside its ``<limit>``.
LIMIT_TOL = 1e-6


@dataclass(frozen=True)
class GripperJoint:
    """One joint of an own gripper: its closed and open positions; ``leader`` (``None``: it drives
    a jaw) is the joint it follows, at ``multiplier * leader + offset``."""

    name: str
    closed: float
    open: float
    leader: str | None = None
    multiplier: float = 1.0
    offset: float = 0.0

    @property
    def driven(self) -> bool:
        return self.leader is None


def _where(path: object, info: JointInfo) -> str:
    return f"{path}:{info.line}" if info.line else str(path)


def _closed_open(path: object, info: JointInfo) -> tuple[float, float]:
    """A driving joint's (closed, open) from its limits: the one nearer zero is closed."""
    bounds = (info.lower, info.upper)
    if info.type == "continuous" or not all(math.isfinite(b) for b in bounds):
        raise URDFError(
            f"{_where(path, info)}: gripper joint {info.name!r} has no finite <limit lower upper>; "
            "give gripper_qpos CLOSED OPEN"
        )
    if info.lower >= info.upper:
        raise URDFError(
            f"{_where(path, info)}: gripper joint {info.name!r} has limits lower {info.lower:g} "
            f">= upper {info.upper:g}"
        )
    closed, opened = sorted(bounds, key=abs)
    if abs(closed) == abs(opened):
        closed, opened = info.lower, info.upper
    return closed, opened


def gripper_joints(
    path: object,
    joints: dict[str, JointInfo],
    listed: Sequence[str],
    qpos: tuple[float, float] | None = None,
) -> tuple[GripperJoint, ...]:
    """The gripper joints ``listed`` (first: the one ``qpos = (closed, open)`` is given for), then
    the URDF's followers of them in file order (module docstring). ``joints``: every joint of the
    URDF ``path`` by name. Raises :class:`URDFError` / :class:`ConfigError`."""
    names = list(listed)
    if not names:
        return ()
    followers = [n for n, j in joints.items() if j.mimic is not None and j.type in MOVABLE_TYPES]
    gripper = set(names)
    grown = True
    while grown:  # followers of followers
        grown = False
        for n in followers:
            if n not in gripper and joints[n].mimic in gripper:
                names.append(n)
                gripper.add(n)
                grown = True
    first = joints[names[0]]
    if first.mimic in gripper:
        raise ConfigError(
            f"gripper_joints: {first.name!r} mimics {first.mimic!r}; list the joint it follows "
            "first (its positions define closed and open)"
        )
    out: dict[str, GripperJoint] = {}
    pending = list(names)
    while pending:
        progress = False
        for n in list(pending):
            info = joints[n]
            leader = info.mimic if info.mimic in gripper else None
            if leader is None:
                closed, opened = (
                    qpos if n == names[0] and qpos is not None else _closed_open(path, info)
                )
                out[n] = GripperJoint(n, float(closed), float(opened))
            elif leader in out:
                lead, m, c = out[leader], info.mimic_multiplier, info.mimic_offset
                if m == 0.0:
                    raise URDFError(
                        f"{_where(path, info)}: gripper joint {n!r} mimics {leader!r} with "
                        "multiplier 0: it never moves"
                    )
                closed, opened = m * lead.closed + c, m * lead.open + c
                lo, hi = info.lower, info.upper
                if (
                    info.has_limit
                    and info.type != "continuous"
                    and (
                        min(closed, opened) < lo - LIMIT_TOL or max(closed, opened) > hi + LIMIT_TOL
                    )
                ):
                    raise URDFError(
                        f"{_where(path, info)}: gripper joint {n!r} mimics {leader!r} "
                        f"(multiplier {m:g}, offset {c:g}): from {leader!r} closed {lead.closed:g} "
                        f"to open {lead.open:g} it would move from {closed:g} to {opened:g}, "
                        f"outside its <limit> [{lo:g}, {hi:g}]: the gripper could not open"
                    )
                out[n] = GripperJoint(n, closed, opened, leader, m, c)
            else:
                continue
            pending.remove(n)
            progress = True
        if not progress:
            raise URDFError(
                f"{path}: gripper joints {pending} mimic each other in a cycle"
            )  # pragma: no cover - a URDF tree's mimics form no cycle in practice
    return tuple(out[n] for n in names)
