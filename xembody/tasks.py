"""The task table: every task is one :class:`TaskSpec` in :data:`TASKS`, read by every layer.

A :class:`TaskSpec` is plain data (no simulator import). It declares:

- the scene: the robosuite environment (``robosuite_env``; ``None`` for a task that exists on
  Fetch only), the Fetch scene (``fetch_scene``), the instruction, the horizon and the objects. Objects
  are listed in the order their poses appear in the observation ``object_state``:
  ``7 * len(objects)`` numbers, each object's position (m) and quaternion (xyzw, qw >= 0) in the
  robot's canonical base frame;
- the start in the canonical frame (docs/conventions.md, "Task geometry"): the TCP at
  ``start_position`` pointing straight down with the fingers closing along canonical y (180 deg
  about x), perturbed per episode by Gaussian noise of ``start_noise`` (metres, radians; clipped
  at two standard deviations);
- the reach an arm needs (``reach_region``, checked before collection by
  :mod:`xembody.envs.reach`) and which built-in arms miss it (``unreachable``);
- the scripted expert (``expert``, a class of :mod:`xembody.envs.experts`) and its parameters
  (``hover``, ``lift``);
- success (``success``: the simulator's own check, stated in words);
- the diagnostic's default action chunk (``diagnose_chunk``).

Adding a task is one entry here and a test (docs/add-a-task.md).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from xembody.errors import ConfigError, closest

#: How an arm is placed at reset (docs/conventions.md, "Task geometry"): ``canonical`` (IK to the
#: task's start TCP pose, the same on every robot) or ``native`` (the simulator's own initial
#: joints). Recorded per episode (``EpisodeMeta.start``).
START_MODES: tuple[str, ...] = ("canonical", "native")


@dataclass(frozen=True)
class TaskObject:
    """One pose in ``object_state``: a robosuite body (``kind="body"``), or for ``"bin_target"``
    the centre of the target bin compartment of the named object (identity orientation)."""

    name: str
    sim_name: str
    kind: str = "body"


@dataclass(frozen=True)
class TaskSpec:
    """One task (see the module docstring)."""

    name: str
    #: robosuite environment; ``None``: the task exists on Fetch only
    robosuite_env: str | None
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
    #: ((x0, x1), (y0, y1), (z0, z1)): the TCP region (canonical frame, m, gripper down) the
    #: expert's grasps need: the object's placement range from the grasp height up to the lift
    #: height; ``None``: not checked
    reach_region: tuple[tuple[float, float], ...] | None = None
    #: the scripted expert: a class name of :mod:`xembody.envs.experts`; ``None``: no expert
    expert: str | None = None
    #: when an episode succeeds (the simulator's own check, in words)
    success: str = ""
    #: the action chunk (steps) the diagnostic's policies predict by default
    diagnose_chunk: int = 1
    #: the gymnasium-robotics scene of the task on Fetch; ``None``: not on Fetch
    fetch_scene: str | None = None
    #: edge length (m) of the object the experts grasp, smallest and largest (robosuite's Lift
    #: cube: 40-44 mm); ``xembody robots check`` closes the gripper on a cube of the middle one
    grasp_size: tuple[float, float] = (0.040, 0.044)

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
    # the cube centre within +-0.03 m of the table centre, 0.56 m in front of the base
    reach_region=((0.53, 0.59), (-0.03, 0.03), (-0.087, 0.063)),
    expert="LiftExpert",
    success="the cube's bottom is more than 4 cm above the table (robosuite Lift)",
    fetch_scene="FetchPickAndPlace",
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
        unreachable=("iiwa",),  # by IK on its URDF, gripper down: misses some grasp poses
        reach_region=((0.32, 0.38), (-0.03, 0.03), (-0.087, 0.063)),
        fetch_scene=None,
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
        unreachable=("iiwa",),  # by IK on its URDF, gripper down: misses every grasp pose
        hover=0.045,
        lift=0.05,
        reach_region=((0.22, 0.28), (-0.03, 0.03), (-0.087, -0.037)),
        fetch_scene=None,
    ),
    "Stack": TaskSpec(
        name="Stack",
        robosuite_env="Stack",
        instruction="stack the red cube on the green cube",
        horizon=300,
        objects=(TaskObject("cubeA", "cubeA_main"), TaskObject("cubeB", "cubeB_main")),
        reach_region=((0.48, 0.64), (-0.08, 0.08), (-0.087, 0.063)),
        expert="StackExpert",
        success="the red cube rests on the green cube, not held by the gripper (robosuite Stack)",
        # single-step policies fail Stack's stages; chunked ones do not (docs/diagnostic.md)
        diagnose_chunk=8,
        grasp_size=(0.040, 0.040),  # robosuite's cube A
    ),
    "PickPlaceCan": TaskSpec(
        name="PickPlaceCan",
        robosuite_env="PickPlaceCan",
        instruction="put the can in the bin on the left",
        horizon=300,
        objects=(TaskObject("can", "Can_main"), TaskObject("target", "can", kind="bin_target")),
        placement=("Can", (0.04, 0.16), (-0.23, -0.13)),
        expert="PickPlaceCanExpert",
        success="the can lies in its bin compartment (robosuite PickPlaceCan)",
        grasp_size=(0.050, 0.050),  # the can's diameter (its mesh)
    ),
    "Reach": TaskSpec(
        name="Reach",
        robosuite_env=None,
        instruction="move the gripper to the red target",
        horizon=50,
        objects=(TaskObject("target", "target"),),
        success="the gripper within 5 cm of the target (gymnasium-robotics FetchReach)",
        fetch_scene="FetchReach",
    ),
}


def robosuite_tasks() -> dict[str, TaskSpec]:
    """The tasks with a robosuite scene (the robosuite arms' environments), in table order."""
    return {name: spec for name, spec in TASKS.items() if spec.robosuite_env is not None}


def fetch_tasks() -> dict[str, TaskSpec]:
    """The tasks with a Fetch scene, in table order."""
    return {name: spec for name, spec in TASKS.items() if spec.fetch_scene is not None}


def get_task(name: str) -> TaskSpec:
    """The :class:`TaskSpec` called ``name`` (exact name, e.g. ``"Lift"``)."""
    try:
        return TASKS[name]
    except KeyError:
        raise ConfigError(
            f"task: expected one of {sorted(TASKS)}, found {name!r}{closest(name, TASKS)}"
        ) from None


__all__ = [
    "START_MODES",
    "TASKS",
    "TaskObject",
    "TaskSpec",
    "fetch_tasks",
    "get_task",
    "robosuite_tasks",
]
