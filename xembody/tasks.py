"""Task specifications: which robosuite environment, instruction, horizon and objects.

A :class:`TaskSpec` is plain data (no simulator import). Objects are listed in the order their
poses appear in the observation ``object_state``: ``7 * len(objects)`` numbers, each object's
position (m) and quaternion (xyzw, qw >= 0) in the robot's canonical base frame.

Each task also fixes its start in the canonical frame (docs/conventions.md, "Task geometry"): the
TCP at :attr:`TaskSpec.start_position` pointing straight down with the fingers closing along
canonical y (180 deg about x), perturbed per episode by Gaussian noise of
:attr:`TaskSpec.start_noise` (metres, radians; clipped at two standard deviations).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from xembody.errors import ConfigError, closest


@dataclass(frozen=True)
class TaskObject:
    """One pose in ``object_state``: a robosuite body (``kind="body"``), or for ``"bin_target"``
    the centre of the target bin compartment of the named object (identity orientation)."""

    name: str
    sim_name: str
    kind: str = "body"


@dataclass(frozen=True)
class TaskSpec:
    """One task: robosuite env name, canonical instruction, horizon (steps) and tracked objects."""

    name: str
    robosuite_env: str
    instruction: str
    horizon: int
    objects: tuple[TaskObject, ...]
    robosuite_kwargs: tuple[tuple[str, object], ...] = ()
    #: (robosuite object name, x_range, y_range): after robosuite's reset the object is re-placed
    #: uniformly (seeded) in this world-frame region (m), which every built-in arm reaches
    placement: tuple[str, tuple[float, float], tuple[float, float]] | None = None
    #: start TCP position (m) in the canonical base frame, gripper pointing down
    start_position: tuple[float, float, float] = (0.45, 0.0, 0.10)
    #: per-episode start perturbation: (position std in m, rotation std in rad per axis)
    start_noise: tuple[float, float] = (0.01, 0.03)
    #: where ``xembody robots calibrate --task`` starts its moves (m, canonical frame, gripper
    #: down): each axis then moves +10 cm or +20 deg, which must stay in the arm's reach
    calibration_position: tuple[float, float, float] = (0.50, 0.0, 0.06)
    #: built-in arms (registry names) that cannot reach the task: no Gymnasium id is registered
    unreachable: tuple[str, ...] = ()
    #: the experts' pick: TCP height (m) above the object before the descent, and how far (m)
    #: Lift's expert raises it (robosuite's Lift succeeds once the cube is 4 cm above the table)
    hover: float = 0.10
    lift: float = 0.15

    @property
    def object_state_dim(self) -> int:
        return 7 * len(self.objects)

    def start_pose(self) -> np.ndarray:
        """The nominal start TCP pose ``(4, 4)`` in the canonical frame (gripper down)."""
        T = np.diag([1.0, -1.0, -1.0, 1.0])  # 180 deg about x
        T[:3, 3] = self.start_position
        return T


_LIFT = TaskSpec(
    name="Lift",
    robosuite_env="Lift",
    instruction="pick up the red cube",
    horizon=200,
    objects=(TaskObject("cube", "cube_main"),),
)

TASKS: dict[str, TaskSpec] = {
    "Lift": _LIFT,
    # Lift for small arms (UR3, z1): the cube 0.35 m in front of the base instead of 0.56 m
    # (world x -0.21: the table's near half), the start above it (docs/conventions.md, "Task
    # geometry"). Not nearer: lifting a cube at 0.27 m puts Panda's elbow (joint 4) at its limit.
    "LiftNear": replace(
        _LIFT,
        name="LiftNear",
        placement=("cube", (-0.24, -0.18), (-0.03, 0.03)),
        start_position=(0.35, 0.0, 0.08),
        calibration_position=(0.30, 0.0, 0.06),
        unreachable=("iiwa",),  # by IK on its URDF, gripper down: misses by up to 72 mm
    ),
    # Lift for arms as small as SO-101 (0.35 m reach, its base 11 cm above the table at the
    # common mount): the cube 0.25 m in front of the base, a hover 4.5 cm and a lift 5 cm above
    # it (docs/conventions.md, "Task geometry"); everything else is Lift's.
    "LiftLow": replace(
        _LIFT,
        name="LiftLow",
        placement=("cube", (-0.34, -0.28), (-0.03, 0.03)),
        start_position=(0.25, 0.0, -0.035),
        # no rotation noise: a 5-DoF arm (SO-101, droll masked) cannot tilt its gripper about x
        # at a given position, and every arm gets the same perturbation
        start_noise=(0.01, 0.0),
        calibration_position=(0.20, 0.0, -0.06),
        unreachable=("iiwa",),  # by IK on its URDF, gripper down: all 24 grasp poses missed
        hover=0.045,
        lift=0.05,
    ),
    "Stack": TaskSpec(
        name="Stack",
        robosuite_env="Stack",
        instruction="stack the red cube on the green cube",
        horizon=300,
        objects=(TaskObject("cubeA", "cubeA_main"), TaskObject("cubeB", "cubeB_main")),
    ),
    "PickPlaceCan": TaskSpec(
        name="PickPlaceCan",
        robosuite_env="PickPlaceCan",
        instruction="put the can in the bin on the left",
        horizon=300,
        objects=(TaskObject("can", "Can_main"), TaskObject("target", "can", kind="bin_target")),
        placement=("Can", (0.04, 0.16), (-0.23, -0.13)),
    ),
}


def get_task(name: str) -> TaskSpec:
    """The :class:`TaskSpec` called ``name`` (exact name, e.g. ``"Lift"``)."""
    try:
        return TASKS[name]
    except KeyError:
        raise ConfigError(
            f"task: expected one of {sorted(TASKS)}, found {name!r}{closest(name, TASKS)}"
        ) from None
