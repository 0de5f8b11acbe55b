"""Per-robot configuration: one frozen, validated :class:`RobotConfig` per embodiment.

A config says everything needed to turn a robot's joint-level recording into the common
representation of docs/conventions.md: which URDF and links to run forward kinematics through, the fixed
transforms from the URDF base link to the canonical base frame (``T_canonical_urdfbase``) and from
the end-effector link to the tool centre point (``T_ee_tcp``), joint names and limits, the gripper's
width range in metres, the control rate, the workspace in the canonical frame, and for simulated
robots how to build it in robosuite.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from xembody.errors import ConfigError
from xembody.robots.transforms import IDENTITY, Transform

#: Names of the seven dimensions of the common action, in order.
ACTION_DIMS: tuple[str, ...] = ("dx", "dy", "dz", "droll", "dpitch", "dyaw", "gripper")
GRIPPER_TYPES: tuple[str, ...] = ("parallel", "none")
NAME_PATTERN = re.compile(r"^[a-z][a-z0-9_]{0,31}$")


def _finite_pair(value: Any, what: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(f"{what}: expected [min, max] numbers, found {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ConfigError(f"{what}: expected finite numbers, found [{lo}, {hi}]")
    if lo > hi:
        raise ConfigError(f"{what}: min {lo} is greater than max {hi} (inverted range)")
    return lo, hi


def _qpos_pair(value: Any) -> tuple[float, float]:
    """One ``gripper.joint_qpos`` entry: two finite numbers (closed, open), in either order."""
    try:
        closed, opened = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(
            f"gripper.joint_qpos: expected [closed, open] numbers, found {value!r}"
        ) from None
    if not (math.isfinite(closed) and math.isfinite(opened)):
        raise ConfigError(f"gripper.joint_qpos: expected finite numbers, found {value!r}")
    return closed, opened


def resolve_urdf(urdf: str, root: Path = Path(".")) -> Path:
    """Resolve a registry ``urdf`` value to a file path (see :attr:`RobotConfig.urdf_path`)."""
    if urdf.startswith("package:"):
        dist, _, rest = urdf[len("package:") :].partition("/")
        if dist == "xembody":
            return Path(__file__).resolve().parent.parent / rest
        if dist == "example-robot-data":
            import sysconfig

            base = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data"
            return base / "robots" / rest
        raise ConfigError(
            f"urdf: unknown package {dist!r} in {urdf!r}; expected 'xembody' or 'example-robot-data'"
        )
    path = Path(urdf)
    return path if path.is_absolute() else (Path(root) / path).resolve()


PAD_SIDES: tuple[str, ...] = ("left", "right")


@dataclass(frozen=True)
class PadLink:
    """One finger pad: a URDF link at the pad's inner face and the gripper joints that move it.

    ``side`` is ``left`` or ``right`` (the TCP's y axis points from the left pads to the right
    ones); ``joints`` are the moving joints of the chain ``ee_link -> link``, in chain order.
    """

    side: str
    link: str
    joints: tuple[str, ...]

    def __post_init__(self) -> None:
        if self.side not in PAD_SIDES:
            raise ConfigError(
                f"gripper.pads.side: expected one of {list(PAD_SIDES)}, found {self.side!r}"
            )
        if not isinstance(self.link, str) or not self.link:
            raise ConfigError(f"gripper.pads.link: expected a link name, found {self.link!r}")
        object.__setattr__(self, "joints", tuple(str(j) for j in self.joints))


def _pad_link(value: Any) -> PadLink:
    if isinstance(value, PadLink):
        return value
    if not isinstance(value, dict) or set(value) != {"side", "link", "joints"}:
        raise ConfigError(
            "gripper.pads: expected entries {'side', 'link', 'joints'}, found "
            f"{sorted(value) if isinstance(value, dict) else value!r}"
        )
    return PadLink(value["side"], value["link"], tuple(value["joints"]))


@dataclass(frozen=True)
class GripperConfig:
    """The gripper: its type, joints, and how its joint positions give the finger gap.

    ``qpos_closed`` / ``qpos_open`` are the position of ``joint_names[0]`` when fully closed and
    fully open; ``width_range`` is the physical gap between the fingers at those two positions, in
    metres. Without ``pads`` the gap in between is interpolated linearly in that joint (exact for
    prismatic fingers). With ``pads`` (linkage grippers) the gap is the distance between the left
    and right pad links along the TCP's y axis by URDF forward kinematics of the gripper joints
    (:func:`xembody.robots.pads.pad_gap`); the linear map then only converts a commanded opening
    into a joint target. With ``joint_qpos`` (a URDF's own gripper: jaws on their own joints, or
    following one by ``<mimic>``) each joint has its own closed and open position, and the gap is
    ``width_range`` interpolated at the mean of the joints' fractions from closed to open (exact
    for prismatic fingers, each moving one jaw; two fingers that stop off-centre on an object
    still read their gap). With ``gap_curve`` (a URDF's own gripper, its gap measured in the
    simulator at evenly spaced fractions from closed to open: a jaw that swings open is not
    linear in its angle) the gap is interpolated in that curve instead of on a line.
    """

    type: str = "parallel"
    joint_names: tuple[str, ...] = ()
    qpos_closed: float = 0.0
    qpos_open: float = 0.0
    width_range: tuple[float, float] = (0.0, 0.08)
    pads: tuple[PadLink, ...] = ()
    #: ``(closed, open)`` position of every ``joint_names`` entry (the first is ``(qpos_closed,
    #: qpos_open)``); empty: the first joint's linear map alone
    joint_qpos: tuple[tuple[float, float], ...] = ()
    #: the gap (m) at fractions ``0, 1/(n-1), ..., 1`` of the way from closed to open,
    #: non-decreasing, from ``width_range[0]`` to ``width_range[1]``; empty: the straight line
    gap_curve: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.type not in GRIPPER_TYPES:
            raise ConfigError(
                f"gripper.type: expected one of {list(GRIPPER_TYPES)}, found {self.type!r}"
            )
        object.__setattr__(self, "joint_names", tuple(str(n) for n in self.joint_names))
        for attr in ("qpos_closed", "qpos_open"):
            value = float(getattr(self, attr))
            if not math.isfinite(value):
                raise ConfigError(f"gripper.{attr}: expected a finite number, found {value}")
            object.__setattr__(self, attr, value)
        lo, hi = _finite_pair(self.width_range, "gripper.width_range")
        if lo < 0:
            raise ConfigError(f"gripper.width_range: expected widths >= 0 m, found min {lo}")
        object.__setattr__(self, "width_range", (lo, hi))
        if self.type == "parallel" and self.joint_names and self.qpos_closed == self.qpos_open:
            raise ConfigError(
                "gripper.qpos_open: must differ from qpos_closed for a parallel gripper"
            )
        pads = tuple(_pad_link(p) for p in self.pads)
        if pads and {p.side for p in pads} != set(PAD_SIDES):
            raise ConfigError(
                "gripper.pads: expected at least one 'left' and one 'right' pad, found sides "
                f"{sorted({p.side for p in pads})}"
            )
        for pad in pads:
            unknown = [j for j in pad.joints if j not in self.joint_names]
            if unknown:
                raise ConfigError(
                    f"gripper.pads[{pad.link!r}].joints: {unknown} not in gripper.joint_names "
                    f"{list(self.joint_names)}"
                )
        object.__setattr__(self, "pads", pads)
        pairs = tuple(_qpos_pair(p) for p in self.joint_qpos)
        if pairs:
            if len(pairs) != len(self.joint_names):
                raise ConfigError(
                    f"gripper.joint_qpos: expected one (closed, open) pair per joint of "
                    f"{list(self.joint_names)}, found {len(pairs)}"
                )
            if pairs[0] != (self.qpos_closed, self.qpos_open):
                raise ConfigError(
                    f"gripper.joint_qpos: the first pair {list(pairs[0])} must be (qpos_closed, "
                    f"qpos_open) = {[self.qpos_closed, self.qpos_open]}"
                )
            same = [n for n, (c, o) in zip(self.joint_names, pairs, strict=True) if c == o]
            if same:
                raise ConfigError(f"gripper.joint_qpos: closed equals open for joint(s) {same}")
        object.__setattr__(self, "joint_qpos", pairs)
        curve = tuple(float(v) for v in self.gap_curve)
        if curve:
            if len(curve) < 2 or not all(math.isfinite(v) and v >= 0 for v in curve):
                raise ConfigError(
                    f"gripper.gap_curve: expected at least 2 finite gaps >= 0 m, found {list(curve)}"
                )
            if any(b < a for a, b in itertools.pairwise(curve)):
                raise ConfigError(
                    f"gripper.gap_curve: expected gaps that do not shrink from closed to open, "
                    f"found {list(curve)}"
                )
            if max(abs(curve[0] - lo), abs(curve[-1] - hi)) > 1e-9:
                raise ConfigError(
                    f"gripper.gap_curve: must run from width_range[0] {lo} to width_range[1] {hi}, "
                    f"found {curve[0]} .. {curve[-1]}"
                )
        object.__setattr__(self, "gap_curve", curve)

    @property
    def qpos_pairs(self) -> tuple[tuple[float, float], ...]:
        """``(closed, open)`` of every gripper joint: ``joint_qpos``, else the first joint's pair
        for each (the joints mirror it)."""
        return self.joint_qpos or ((self.qpos_closed, self.qpos_open),) * len(self.joint_names)


#: Simulator backends: robosuite's built-in arms, gymnasium-robotics' Fetch, and a registered URDF
#: compiled by MuJoCo into a robosuite robot (:mod:`xembody.sim.urdf_robot`).
SIMULATOR_BACKENDS: tuple[str, ...] = ("robosuite", "gymnasium_robotics", "mujoco_urdf")


@dataclass(frozen=True)
class SimulatorSpec:
    """How to build the robot in a simulator (robosuite robot and gripper names).

    For ``mujoco_urdf``, ``robot`` is the name the generated robosuite model is registered under,
    ``gripper`` the robosuite gripper attached at ``ee_link`` (``"urdf"``: the URDF's own gripper
    joints), and ``init_qpos`` robosuite's initial
    arm joints (one per ``joint_names``).
    """

    backend: str = "robosuite"
    robot: str = ""
    gripper: str = ""
    init_qpos: tuple[float, ...] = ()
    #: mujoco_urdf: the attached gripper's turn about its approach axis (deg; 0, 90, 180, 270)
    gripper_roll_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.backend not in SIMULATOR_BACKENDS:
            raise ConfigError(
                f"simulator.backend: expected one of {list(SIMULATOR_BACKENDS)}, found {self.backend!r}"
            )
        if not self.robot:
            raise ConfigError("simulator.robot: expected the simulator's robot name, found ''")
        try:
            q = tuple(float(v) for v in self.init_qpos)
        except (TypeError, ValueError):
            raise ConfigError(
                f"simulator.init_qpos: expected a list of joint positions, found {self.init_qpos!r}"
            ) from None
        if not all(math.isfinite(v) for v in q):
            raise ConfigError(f"simulator.init_qpos: expected finite numbers, found {list(q)}")
        object.__setattr__(self, "init_qpos", q)
        roll = self.gripper_roll_deg
        if isinstance(roll, bool) or not isinstance(roll, int | float) or not math.isfinite(roll):
            raise ConfigError(
                f"simulator.gripper_roll_deg: expected a number of degrees, found {roll!r}"
            )
        object.__setattr__(self, "gripper_roll_deg", float(roll))
        if self.backend == "mujoco_urdf":
            if not self.gripper:
                raise ConfigError(
                    "simulator.gripper: expected the robosuite gripper attached at ee_link "
                    "(e.g. 'PandaGripper'), found ''"
                )
            if not q:
                raise ConfigError(
                    "simulator.init_qpos: expected the initial arm joints of a mujoco_urdf robot, "
                    "found none"
                )


@dataclass(frozen=True)
class RobotConfig:
    """One embodiment. Validated on construction; see the module docstring."""

    name: str
    urdf: str
    base_link: str
    ee_link: str
    joint_names: tuple[str, ...]
    joint_limits: tuple[tuple[float, float], ...]
    gripper: GripperConfig = field(default_factory=GripperConfig)
    T_canonical_urdfbase: Transform = IDENTITY
    T_ee_tcp: Transform = IDENTITY
    control_hz: float = 20.0
    workspace: tuple[tuple[float, float], ...] = ((0.2, 0.8), (-0.4, 0.4), (0.0, 0.6))
    action_mask: tuple[bool, ...] = (True,) * 7
    simulator: SimulatorSpec | None = None
    description: str = ""
    #: Directory that a relative ``urdf`` path is resolved against (not serialized).
    root: Path = field(default=Path("."), compare=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not NAME_PATTERN.match(self.name):
            raise ConfigError(
                f"name: expected lowercase letters, digits and '_' starting with a letter, "
                f"found {self.name!r}"
            )
        for attr in ("urdf", "base_link", "ee_link"):
            if not isinstance(getattr(self, attr), str) or not getattr(self, attr):
                raise ConfigError(
                    f"{attr}: expected a non-empty string, found {getattr(self, attr)!r}"
                )
        names = tuple(str(n) for n in self.joint_names)
        if not names:
            raise ConfigError(
                "joint_names: expected at least one actuated joint (DoF >= 1), found none"
            )
        seen: set[str] = set()
        for n in names:
            if n in seen:
                raise ConfigError(f"joint_names: duplicate joint name {n!r}")
            seen.add(n)
        object.__setattr__(self, "joint_names", names)
        if len(self.joint_limits) != len(names):
            raise ConfigError(
                f"joint_limits: expected {len(names)} [lower, upper] pairs (one per joint), "
                f"found {len(self.joint_limits)}"
            )
        limits = tuple(
            _finite_pair(lim, f"joint_limits[{n}]")
            for n, lim in zip(names, self.joint_limits, strict=True)
        )
        object.__setattr__(self, "joint_limits", limits)
        rate = float(self.control_hz)
        if not (math.isfinite(rate) and rate > 0):
            raise ConfigError(f"control_hz: expected a positive number, found {self.control_hz!r}")
        object.__setattr__(self, "control_hz", rate)
        if len(self.workspace) != 3:
            raise ConfigError(
                f"workspace: expected [[xmin,xmax],[ymin,ymax],[zmin,zmax]], found {self.workspace!r}"
            )
        ws = tuple(
            _finite_pair(r, f"workspace.{ax}") for ax, r in zip("xyz", self.workspace, strict=True)
        )
        object.__setattr__(self, "workspace", ws)
        mask = tuple(bool(m) for m in self.action_mask)
        if len(mask) != 7:
            raise ConfigError(
                f"action_mask: expected 7 booleans ({', '.join(ACTION_DIMS)}), found {len(mask)}"
            )
        object.__setattr__(self, "action_mask", mask)
        for attr in ("T_canonical_urdfbase", "T_ee_tcp"):
            if not isinstance(getattr(self, attr), Transform):
                raise ConfigError(
                    f"{attr}: expected a Transform, found {type(getattr(self, attr)).__name__}"
                )
        object.__setattr__(self, "root", Path(self.root))

    @property
    def dof(self) -> int:
        """Number of actuated arm joints."""
        return len(self.joint_names)

    @property
    def urdf_path(self) -> Path:
        """The URDF file.

        ``package:<dist>/<path>`` resolves inside an installed package's data (``package:xembody/``
        for URDFs shipped with xembody, ``package:example-robot-data/`` for example-robot-data's
        robots); a relative path resolves against the registry file's directory.
        """
        return resolve_urdf(self.urdf, self.root)

    @property
    def has_wrist_camera(self) -> bool:
        return self.simulator is not None and self.simulator.backend in ("robosuite", "mujoco_urdf")

    # ----------------------------------------------------------------- (de)serialization
    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "description": self.description,
            "urdf": self.urdf,
            "base_link": self.base_link,
            "ee_link": self.ee_link,
            "dof": self.dof,
            "joint_names": list(self.joint_names),
            "joint_limits": [list(lim) for lim in self.joint_limits],
            "T_canonical_urdfbase": self.T_canonical_urdfbase.to_dict(),
            "T_ee_tcp": self.T_ee_tcp.to_dict(),
            "gripper": {
                "type": self.gripper.type,
                "joint_names": list(self.gripper.joint_names),
                "qpos_closed": self.gripper.qpos_closed,
                "qpos_open": self.gripper.qpos_open,
                "width_range": list(self.gripper.width_range),
                **(
                    {
                        "pads": [
                            {"side": p.side, "link": p.link, "joints": list(p.joints)}
                            for p in self.gripper.pads
                        ]
                    }
                    if self.gripper.pads
                    else {}
                ),
                **(
                    {"joint_qpos": [list(p) for p in self.gripper.joint_qpos]}
                    if self.gripper.joint_qpos
                    else {}
                ),
                **({"gap_curve": list(self.gripper.gap_curve)} if self.gripper.gap_curve else {}),
            },
            "control_hz": self.control_hz,
            "workspace": [list(r) for r in self.workspace],
            "action_mask": list(self.action_mask),
        }
        if self.simulator is not None:
            out["simulator"] = {
                "backend": self.simulator.backend,
                "robot": self.simulator.robot,
                "gripper": self.simulator.gripper,
                **(
                    {"init_qpos": list(self.simulator.init_qpos)}
                    if self.simulator.init_qpos
                    else {}
                ),
                **(
                    {"gripper_roll_deg": self.simulator.gripper_roll_deg}
                    if self.simulator.backend == "mujoco_urdf"
                    else {}
                ),
            }
        return out


__all__ = [
    "ACTION_DIMS",
    "GRIPPER_TYPES",
    "GripperConfig",
    "PadLink",
    "RobotConfig",
    "SimulatorSpec",
    "resolve_urdf",
]
