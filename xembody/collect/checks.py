"""The recording checks: every reason a native episode cannot enter a dataset.

One implementation, run by ``xembody build`` on every recording it reads
(:mod:`xembody.rlds.plan`) and by ``xembody ingest`` on every converted episode before anything
is written (:mod:`xembody.interchange.ingest`). :func:`check_episode` returns the reasons (empty:
the episode is fine); it never raises on bad data.

Checks, in this order (``docs/conventions.md`` for the units):

- **structure**: shapes, NaN/Inf, at least one step, strictly increasing timestamps. These are
  :class:`~xembody.collect.recording.Episode`'s own validation, run when an episode is built or
  read; :func:`structure_problems` re-runs that one place on the arrays as they are now.
- **robot**, **joint_names** (the registry's, in order), **length** (>= :data:`MIN_STEPS`),
  **control_hz** (the registry's).
- **joint limits**: every joint position inside the registry limits +/- :data:`JOINT_LIMIT_TOLERANCE`.
  Joints (of the offending joint's kind, revolute or prismatic) that all fit once divided by 57.3
  "look like degrees"; once divided by 1000 "look like millimetres" (:func:`unit_hint`).
- **joint jump**: between two steps no joint moves more than :data:`JUMP_FACTOR` x its velocity
  limit x dt + :data:`JUMP_SLACK`. Velocity limits come from the URDF's ``<limit velocity>``; a
  joint without one (``velocity="0"``, as in the URDFs exported from robosuite's MJCF) is held to
  :data:`DEFAULT_REVOLUTE_SPEED` (one turn per second, faster than the published joint speeds of
  the registered arms) / :data:`DEFAULT_PRISMATIC_SPEED`.
- **workspace**: the TCP (URDF forward kinematics) within the robot's reach: the sphere about the
  canonical base origin whose radius is the summed link lengths of the chain (every fixed offset
  from the canonical base to the TCP, plus each prismatic joint's largest travel), times
  ``1 +`` :data:`REACH_MARGIN`. The TCP of any configuration with the prismatic joints inside
  their travel lies in that sphere, so for an arm of revolute joints only (every built-in robot)
  this check cannot fail; it catches prismatic joints far outside their travel (millimetres).
- **gripper**: the commanded opening ``common_action[:, 6]`` in [0, 1]; the first gripper joint's
  position within the registry's closed..open range widened by :data:`GRIPPER_RANGE_TOLERANCE`
  of that range on both sides (simulated fingers overshoot the registry's range).

An end-effector-only episode (``state``, no joints) has no joint limits, jumps or FK to check:
its **workspace** check takes the stored TCP position, its **state** check the quaternion's unit
norm (within :data:`QUAT_NORM_TOLERANCE`) and a finger gap >= 0 and <= :data:`MAX_GAP_M`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from xembody.collect.recording import Episode
from xembody.errors import RecordingError
from xembody.robots.config import RobotConfig

#: An end-effector-only state's quaternion norm may differ from 1 by this much.
QUAT_NORM_TOLERANCE = 1e-3
#: An end-effector-only state's finger gap (m) beyond this is no gap in metres.
MAX_GAP_M = 0.5
#: Joint positions may exceed the registry limits by this much (rad or m) before quarantine.
JOINT_LIMIT_TOLERANCE = 0.01
MIN_STEPS = 2
#: Degrees per radian: a column that fits the limits once divided by this looks like degrees.
DEGREES_PER_RADIAN = 180.0 / math.pi
#: A column that fits the limits once divided by this looks like millimetres.
MILLI = 1000.0
#: Jump check: allowed motion between two steps = JUMP_FACTOR * speed * dt + JUMP_SLACK. Joints
#: of real robosuite episodes move at up to 1.7x their URDF velocity limit (panda, PickPlaceCan):
#: the simulator does not enforce it.
JUMP_FACTOR = 3.0
JUMP_SLACK = 0.02
#: Speed limits for joints whose URDF gives none (rad/s: one turn per second; m/s).
DEFAULT_REVOLUTE_SPEED = 2.0 * math.pi
DEFAULT_PRISMATIC_SPEED = 1.0
#: The reach sphere is the summed link lengths times (1 + REACH_MARGIN).
REACH_MARGIN = 0.05
#: The first gripper joint may leave its closed..open range by this fraction of the range (real
#: robosuite episodes go beyond both ends: kinova3's fingers).
GRIPPER_RANGE_TOLERANCE = 2.0
#: A unit hint needs the worst value this far outside the limits, as a fraction of the range
#: (a simulator's overshoot of a few hundredths of a radian is no unit mistake).
HINT_MIN_EXCESS = 0.1


@dataclass(frozen=True)
class ChainFacts:
    """What the checks need from a robot's URDF, per registry joint (registry order).

    ``kinds``: ``"revolute"`` or ``"prismatic"``; ``speeds``: velocity limit (rad/s or m/s);
    ``speed_from_urdf``: whether that limit is the URDF's (else the default); ``reach``: the
    radius of the reach sphere without margin (m); ``gripper_kind``: the first gripper joint's
    type in the URDF (``None``: not in the URDF).
    """

    kinds: tuple[str, ...]
    speeds: tuple[float, ...]
    speed_from_urdf: tuple[bool, ...]
    reach: float
    gripper_kind: str | None


_FACTS: dict[tuple[object, ...], ChainFacts] = {}


def chain_facts(config: RobotConfig) -> ChainFacts:
    """The (cached) :class:`ChainFacts` of ``config``, read with yourdfpy."""
    key = (
        str(config.urdf_path),
        config.base_link,
        config.ee_link,
        config.joint_names,
        config.joint_limits,
        config.gripper.joint_names,
        config.T_canonical_urdfbase,
        config.T_ee_tcp,
    )
    facts = _FACTS.get(key)
    if facts is None:
        facts = _read_chain_facts(config)
        _FACTS[key] = facts
    return facts


def _read_chain_facts(config: RobotConfig) -> ChainFacts:
    from xembody.robots.urdf_model import load_urdf

    model = load_urdf(config.urdf_path)
    chain = model.chain(config.base_link, config.ee_link)
    urdf_joints = {joint.name: joint for joint in model.robot.joints}
    in_chain = {joint.name for joint in chain.joints}
    limits = dict(zip(config.joint_names, config.joint_limits, strict=True))
    reach = float(np.linalg.norm(config.T_canonical_urdfbase.translation))
    reach += float(np.linalg.norm(config.T_ee_tcp.translation))
    for joint in reversed(chain.joints):  # from the end effector down
        reach += float(np.linalg.norm(joint.origin[:3, 3]))
        if joint.type == "prismatic" and joint.name in limits:
            reach += max(abs(v) for v in limits[joint.name])
    kinds, speeds, from_urdf = [], [], []
    for name in config.joint_names:
        info = model.joints.get(name) if name in in_chain else None
        kind = "prismatic" if info is not None and info.type == "prismatic" else "revolute"
        limit = urdf_joints[name].limit if info is not None else None
        velocity = 0.0 if limit is None or limit.velocity is None else float(limit.velocity)
        ok = math.isfinite(velocity) and velocity > 0
        default = DEFAULT_PRISMATIC_SPEED if kind == "prismatic" else DEFAULT_REVOLUTE_SPEED
        kinds.append(kind)
        speeds.append(velocity if ok else default)
        from_urdf.append(ok)
    grip = config.gripper.joint_names[0] if config.gripper.joint_names else None
    info = None if grip is None else model.joints.get(grip)
    gripper_kind = None if info is None else str(info.type)
    return ChainFacts(tuple(kinds), tuple(speeds), tuple(from_urdf), reach, gripper_kind)


def structure_problems(episode: Episode) -> list[str]:
    """Shapes, NaN/Inf, zero steps, timestamps: :class:`Episode`'s own validation, re-run.

    The arrays of a frozen episode are still mutable numpy arrays; this runs
    ``Episode.__post_init__`` on them as they are now.
    """
    try:
        dataclasses.replace(episode)
    except RecordingError as exc:
        return [str(exc)]
    return []


def unit_hint(
    values: np.ndarray, lo: np.ndarray, hi: np.ndarray, kind: str | None, tol: float
) -> str:
    """``"; looks like degrees: ..."`` / ``"; looks like millimetres: ..."`` or ``""``.

    ``values  # (T, n)``: every column of one kind of joint (``(T,)`` for one joint), at least one
    of them outside ``[lo - tol, hi + tol]`` (``lo``, ``hi  # (n,)``); ``kind`` the joints' type
    (``None``: unknown, both hints are tried). A hint needs every column to fit once divided by
    57.3 (degrees; not for prismatic joints) or by 1000 (millimetres), and the worst value to lie
    more than :data:`HINT_MIN_EXCESS` of its range outside the limits (a simulator's overshoot
    of a few hundredths of a radian is no unit mistake).
    """
    v = np.asarray(values, dtype=np.float64)
    v = v[:, None] if v.ndim == 1 else v
    low, high = np.atleast_1d(lo).astype(np.float64), np.atleast_1d(hi).astype(np.float64)

    def fits(x: np.ndarray) -> bool:
        return bool(np.all((x >= low - tol) & (x <= high + tol)))

    excess = np.max(np.maximum(low - v, v - high), axis=0)  # (n,)
    if not np.any(excess > HINT_MIN_EXCESS * np.maximum(high - low, 1e-12)):
        return ""
    if kind != "prismatic" and fits(v / DEGREES_PER_RADIAN):
        return "; looks like degrees: convert to radians"
    if fits(v / MILLI):
        if kind == "revolute":
            return "; looks like millimetres (values x1000): convert to radians"
        return "; looks like millimetres: convert to metres"
    return ""


def check_episode(config: RobotConfig, episode: Episode) -> list[str]:
    """Every reason to leave ``episode`` out of a dataset (empty: it is fine).

    See the module docstring for the checks. Steps are the episode's own (0-based).
    """
    structure = structure_problems(episode)
    if structure:
        return structure
    meta = episode.meta
    problems: list[str] = []
    if meta.robot != config.name:
        problems.append(f"robot: recorded {meta.robot!r}, expected {config.name!r}")
    if tuple(meta.joint_names) != config.joint_names:
        problems.append(
            f"joint_names: recorded {list(meta.joint_names)}, registry has {list(config.joint_names)}"
        )
        return problems
    if episode.num_steps < MIN_STEPS:
        problems.append(f"length: {episode.num_steps} step(s), need at least {MIN_STEPS}")
    if abs(meta.control_hz - config.control_hz) > 1e-6:
        problems.append(
            f"control_hz: recorded {meta.control_hz:g} Hz, registry {config.control_hz:g} Hz "
            "(resample before building)"
        )
    facts = chain_facts(config)
    if episode.state is not None:
        problems += _ee_state(episode.state)
        problems += _reach(facts, episode.state[:, :3])
        problems += _gripper(config, facts, episode)
        return problems
    problems += _joint_limits(config, facts, episode.joint_positions)
    problems += _jumps(config, facts, episode.joint_positions, episode.timestamps)
    problems += _workspace(config, facts, episode.joint_positions)
    problems += _gripper(config, facts, episode)
    return problems


def _ee_state(state: np.ndarray) -> list[str]:
    """An end-effector-only state: unit quaternions, a finger gap in metres."""
    problems = []
    norm = np.linalg.norm(state[:, 3:7], axis=1)
    bad = np.abs(norm - 1.0) > QUAT_NORM_TOLERANCE
    if bad.any():
        step = int(np.argmax(bad))
        problems.append(
            f"state: quaternion norm {norm[step]:.4f} at step {step}, expected 1 (+/- "
            f"{QUAT_NORM_TOLERANCE:g})"
        )
    gap = state[:, 7]
    bad = (gap < 0) | (gap > MAX_GAP_M)
    if bad.any():
        step = int(np.argmax(bad))
        hint = "; looks like millimetres: convert to metres" if gap.max() > MAX_GAP_M else ""
        problems.append(
            f"state: gripper width {gap[step]:+.4f} m at step {step}, expected 0..{MAX_GAP_M:g} m"
            f"{hint}"
        )
    return problems


def _unit(kind: str) -> str:
    return "m" if kind == "prismatic" else "rad"


def _joint_limits(config: RobotConfig, facts: ChainFacts, q: np.ndarray) -> list[str]:
    limits = np.asarray(config.joint_limits)  # (dof, 2)
    tol = JOINT_LIMIT_TOLERANCE
    bad = (q < limits[:, 0] - tol) | (q > limits[:, 1] + tol)  # (T, dof)
    if not bad.any():
        return []
    step, joint = (int(v) for v in np.argwhere(bad)[0])
    lo, hi = limits[joint]
    kind = facts.kinds[joint]
    same = [j for j, k in enumerate(facts.kinds) if k == kind]  # the columns of this unit
    hint = unit_hint(q[:, same], limits[same, 0], limits[same, 1], kind, tol)
    return [
        f"joint limits: {config.joint_names[joint]} = {q[step, joint]:+.4f} {_unit(kind)} at step "
        f"{step} outside [{lo:+.4f}, {hi:+.4f}] (+/- {tol} {_unit(kind)}){hint}"
    ]


def _jumps(config: RobotConfig, facts: ChainFacts, q: np.ndarray, t: np.ndarray) -> list[str]:
    if q.shape[0] < 2:
        return []
    speeds = np.asarray(facts.speeds)  # (dof,)
    dt = np.diff(t)  # (T - 1,)
    allowed = JUMP_FACTOR * speeds[None, :] * dt[:, None] + JUMP_SLACK  # (T - 1, dof)
    moved = np.abs(np.diff(q, axis=0))
    bad = moved > allowed
    if not bad.any():
        return []
    step, joint = (int(v) for v in np.argwhere(bad)[0])
    unit = _unit(facts.kinds[joint])
    source = "URDF" if facts.speed_from_urdf[joint] else "default, the URDF gives none"
    return [
        f"joint jump: {config.joint_names[joint]} moves {moved[step, joint]:.4f} {unit} from step "
        f"{step} to {step + 1} ({dt[step]:.4g} s); its velocity limit {speeds[joint]:.4g} "
        f"{unit}/s ({source}) allows at most {allowed[step, joint]:.4f} {unit} "
        f"({JUMP_FACTOR:g} x limit x dt + {JUMP_SLACK:g})"
    ]


def _workspace(config: RobotConfig, facts: ChainFacts, q: np.ndarray) -> list[str]:
    from xembody.robots.kinematics import kinematics_for

    return _reach(facts, kinematics_for(config).fk(q)[:, :3, 3])


def _reach(facts: ChainFacts, p: np.ndarray) -> list[str]:
    """``p  # (T, 3)``: TCP positions in the canonical base frame, within the robot's reach."""
    distance = np.linalg.norm(p, axis=1)  # (T,)
    reach = facts.reach * (1.0 + REACH_MARGIN)
    bad = distance > reach
    if not bad.any():
        return []
    step = int(np.argmax(bad))
    x, y, z = p[step]
    return [
        f"workspace: TCP at ({x:+.3f}, {y:+.3f}, {z:+.3f}) m at step {step}, {distance[step]:.3f} "
        f"m from the base, outside the robot's reach {reach:.3f} m (summed link lengths "
        f"+ {REACH_MARGIN:.0%})"
    ]


def _gripper(config: RobotConfig, facts: ChainFacts, episode: Episode) -> list[str]:
    problems: list[str] = []
    grip = episode.common_action[:, 6]
    if np.any((grip < 0) | (grip > 1)):
        step = int(np.argwhere((grip < 0) | (grip > 1))[0][0])
        hint = ""
        if np.all((grip >= -1) & (grip <= 1)):
            hint = (
                "; looks like a -1..+1 command (robosuite: -1 = open, +1 = close): give the "
                "opening (1 - command) / 2"
            )
        problems.append(
            f"common_action gripper: {grip[step]:g} at step {step}, expected an opening in "
            f"[0, 1] (1 = open){hint}"
        )
    g = config.gripper
    gq = episode.gripper_qpos
    if g.type == "none" or not g.joint_names or gq.shape[1] == 0:
        return problems
    lo, hi = sorted((g.qpos_closed, g.qpos_open))
    tol = GRIPPER_RANGE_TOLERANCE * (hi - lo)
    first = gq[:, 0]
    bad = (first < lo - tol) | (first > hi + tol)
    if bad.any():
        step = int(np.argmax(bad))
        hint = unit_hint(first, np.array([lo]), np.array([hi]), facts.gripper_kind, tol)
        problems.append(
            f"gripper_qpos: {g.joint_names[0]} = {first[step]:+.4f} at step {step} outside "
            f"[{lo - tol:+.4f}, {hi + tol:+.4f}] (closed {g.qpos_closed:+.4f}, open "
            f"{g.qpos_open:+.4f}, +/- {GRIPPER_RANGE_TOLERANCE:.0%} of that range){hint}"
        )
    return problems


__all__ = [
    "DEFAULT_PRISMATIC_SPEED",
    "DEFAULT_REVOLUTE_SPEED",
    "GRIPPER_RANGE_TOLERANCE",
    "HINT_MIN_EXCESS",
    "JOINT_LIMIT_TOLERANCE",
    "JUMP_FACTOR",
    "JUMP_SLACK",
    "MIN_STEPS",
    "REACH_MARGIN",
    "ChainFacts",
    "chain_facts",
    "check_episode",
    "structure_problems",
    "unit_hint",
]
