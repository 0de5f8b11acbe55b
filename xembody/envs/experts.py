"""Scripted experts, written once in the common action space (no per-robot branches).

Each expert reads only the observation (``state``: TCP pose in the canonical frame + opening,
``object_state``: object poses in the same frame) and returns the scaled 7-D common action. It
steers the TCP straight down (TCP z along canonical -z) with the fingers' closing axis (TCP y)
aligned to a face of the object, approaches, grasps and moves through waypoints.

``failure_fraction`` makes that fraction of episodes (drawn per episode from the expert's seeded
generator) go wrong realistically: the grasp is aimed a few centimetres beside the object, or the
object is released too early (as the lift starts; in Stack while carrying). ``action_noise`` adds Gaussian noise (in scaled units) to the
translation of every action.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from xembody.errors import ConfigError
from xembody.normalize.actions import encode_rotation_delta
from xembody.normalize.rotations import angle_between, quat_xyzw_to_matrix
from xembody.normalize.scaling import ROTATION_BOUND_RAD, TRANSLATION_BOUND_M
from xembody.tasks import TASKS, get_task

OPEN, CLOSED = 1.0, 0.0
FAILURE_MODES: tuple[str, ...] = ("miss_grasp", "early_release")


def _yaw_of(R: np.ndarray) -> float:
    """Yaw (rad) of the object's x axis about canonical z."""
    return float(np.arctan2(R[1, 0], R[0, 0]))


def down_rotation(closing_angle: float) -> np.ndarray:
    """TCP rotation pointing straight down with its y (closing) axis at ``closing_angle`` in xy."""
    c, s = np.cos(closing_angle), np.sin(closing_angle)
    y = np.array([c, s, 0.0])
    z = np.array([0.0, 0.0, -1.0])
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=1)


def _wrap(angle: float, period: float) -> float:
    return float((angle + period / 2) % period - period / 2)


@dataclass
class _Episode:
    phase: int = 0
    count: int = 0
    failure: str | None = None
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    closing_angle: float | None = None
    anchor: np.ndarray | None = None
    retries: int = 0
    #: where the TCP holds while the fingers close (fixed at the first close step)
    close_goal: np.ndarray | None = None
    #: the gripper width at the previous closing step (m)
    last_width: float | None = None


class ScriptedExpert:
    """Waypoint pick(-and-place) expert; subclasses define the waypoints of one task."""

    task: str = ""
    #: max translation per step, scaled units (1 = 0.05 m)
    max_speed: float = 0.3
    gain: float = 0.3
    rot_gain: float = 0.5
    #: max translation per step on the final approach to a grasp
    approach_speed: float = 0.15
    #: min translation per step on that approach, until the goal (0.06 = 3 mm): a proportional
    #: approach slows to ~1.5 mm per step where it closes, and a policy that has learned it
    #: creeps, and hovers open above the cube (docs/diagnostic.md, "What made pooling work")
    min_approach_speed: float = 0.06
    #: max rotation per step, scaled units (1 = 0.5 rad)
    max_rot_speed: float = 0.1
    #: closing steps before a lift may start, and the most the expert waits for the fingers
    min_close_steps: int = 4
    max_close_steps: int = 16
    #: the fingers have settled when the width changed by less than this in one step (m)
    settled_m: float = 0.0005

    def __init__(
        self,
        seed: int | None = None,
        *,
        failure_fraction: float = 0.0,
        action_noise: float = 0.0,
        task: str | None = None,
    ) -> None:
        if not 0.0 <= failure_fraction <= 1.0:
            raise ConfigError(
                f"failure_fraction: expected a number in [0, 1], found {failure_fraction}"
            )
        if action_noise < 0:
            raise ConfigError(f"action_noise: expected >= 0, found {action_noise}")
        #: the task's geometry (hover and lift heights): ``task``, else the expert's own task
        self.spec = get_task(task or self.task)
        self.rng = np.random.default_rng(seed)
        self.failure_fraction = float(failure_fraction)
        self.action_noise = float(action_noise)
        self.ep = _Episode()
        self._started = False

    # ------------------------------------------------------------------ episode control
    def reset(self) -> None:
        """Start a new episode (draws whether and how it will fail)."""
        self.ep = _Episode()
        self._started = True
        if self.rng.random() < self.failure_fraction:
            self.ep.failure = str(self.rng.choice(FAILURE_MODES))
            ang = self.rng.uniform(0, 2 * np.pi)
            self.ep.offset = 0.07 * np.array([np.cos(ang), np.sin(ang), 0.0])

    @property
    def will_fail(self) -> bool:
        return self.ep.failure is not None

    # ------------------------------------------------------------------ primitives
    def _move(
        self,
        p: np.ndarray,
        R: np.ndarray,
        goal: np.ndarray,
        R_goal: np.ndarray,
        grip: float,
        speed: float | None = None,
        min_speed: float = 0.0,
    ) -> np.ndarray:
        a = np.zeros(7)
        full = (goal - p) / TRANSLATION_BOUND_M  # the whole remaining translation, scaled
        d = full * self.gain
        n = float(np.linalg.norm(d))
        limit = self.max_speed if speed is None else speed
        if n > limit:
            d *= limit / n
        elif n < min_speed:  # at least min_speed, never past the goal
            d = full * min(1.0, min_speed / max(float(np.linalg.norm(full)), 1e-12))
        a[:3] = d
        euler = encode_rotation_delta(R_goal @ R.T, "rpy")
        a[3:6] = np.clip(
            euler / ROTATION_BOUND_RAD * self.rot_gain, -self.max_rot_speed, self.max_rot_speed
        )
        a[6] = grip
        if self.action_noise > 0:
            a[:3] += self.rng.normal(0.0, self.action_noise, 3)
        return np.clip(a, [-1] * 6 + [0], [1] * 7).astype(np.float32)

    def _grasp_rotation(
        self, R_tcp: np.ndarray, R_obj: np.ndarray, symmetric: int = 4
    ) -> np.ndarray:
        """Down rotation whose closing axis is the object face normal nearest the current one."""
        if self.ep.closing_angle is None:
            current = float(np.arctan2(R_tcp[1, 1], R_tcp[0, 1]))
            period = 2 * np.pi / symmetric
            face = _yaw_of(R_obj)
            self.ep.closing_angle = current + _wrap(face - current, period)
        return down_rotation(self.ep.closing_angle)

    def _retry_if_dropped(self, p: np.ndarray, obj_p: np.ndarray) -> bool:
        """Start over from the hover phase when the held object is no longer in the hand.

        Perturbed (failing) episodes never retry. Returns True when restarting.
        """
        if self.ep.failure is not None or np.linalg.norm(obj_p - p) < 0.04:
            return False
        self.ep = _Episode(failure=None, retries=self.ep.retries + 1)
        return True

    def _carry_grip(self, p: np.ndarray, held_p: np.ndarray) -> float | None:
        """The gripper command while carrying the object at ``held_p``: closed, open once an
        early release has begun; ``None`` when it was dropped and the episode starts over
        (:meth:`_retry_if_dropped`)."""
        ep = self.ep
        grip = OPEN if ep.failure == "early_release" and ep.phase >= 4 else CLOSED
        if ep.phase in (4, 5) and self._retry_if_dropped(p, held_p):
            return None
        return grip

    def _advance(self, done: bool | np.bool_, min_count: int = 0) -> None:
        self.ep.count += 1
        if done and self.ep.count >= min_count:
            self.ep.phase += 1
            self.ep.count = 0

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The scaled common action ``(7,)`` float32 for observation ``obs``."""
        if not self._started:
            self.reset()
        state = np.asarray(obs["state"], dtype=np.float64)
        objects = np.asarray(obs["object_state"], dtype=np.float64).reshape(-1, 7)
        p, R = state[:3], quat_xyzw_to_matrix(state[3:7])
        return self._policy(p, np.asarray(R), float(state[7]), objects)

    def _policy(
        self, p: np.ndarray, R: np.ndarray, width: float, objects: np.ndarray
    ) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    # ------------------------------------------------------------------ shared pick sequence
    def _pick(
        self, p: np.ndarray, R: np.ndarray, width: float, obj: np.ndarray, grasp_dz: float
    ) -> np.ndarray | None:
        """Phases 0-2 (hover, descend, close); returns None once the object is held."""
        ep = self.ep
        obj_p = obj[:3]
        R_obj = np.asarray(quat_xyzw_to_matrix(obj[3:7]))
        R_goal = self._grasp_rotation(R, R_obj)
        aim = obj_p + (ep.offset if ep.failure == "miss_grasp" else 0.0)
        rot_err = np.degrees(angle_between(R_goal, R))
        if ep.phase == 0:  # hover above
            goal = aim + np.array([0.0, 0.0, self.spec.hover])
            err = goal - p
            self._advance(np.linalg.norm(err[:2]) < 0.01 and abs(err[2]) < 0.02 and rot_err < 4)
            return self._move(p, R, goal, R_goal, OPEN)
        if ep.phase == 1:  # descend
            goal = aim + np.array([0.0, 0.0, grasp_dz])
            err = goal - p
            self._advance(
                (np.linalg.norm(err[:2]) < 0.006 and abs(err[2]) < 0.006) or ep.count > 60
            )
            return self._move(
                p, R, goal, R_goal, OPEN,
                speed=self.approach_speed, min_speed=self.min_approach_speed,
            )  # fmt: skip
        if ep.phase == 2:  # close
            # Hold where the closing started. Following the object instead is a feedback loop:
            # fingers that press the object into the table (the Robotiq linkages do) move it
            # down, the goal follows, the arm pushes harder, and the demos teach "dive while
            # closing" (docs/diagnostic.md, "What made pooling work").
            if ep.close_goal is None:
                ep.close_goal = aim + np.array([0.0, 0.0, grasp_dz])
            # Lift once the fingers have settled (on the object, or fully closed), not after a
            # fixed count: a fixed wait leaves steps whose state no longer changes but whose
            # action does (hold, then lift), and a memoryless policy averages them into a
            # creeping lift before the fingers hold.
            settled = ep.last_width is not None and abs(width - ep.last_width) < self.settled_m
            ep.last_width = width
            self._advance(
                settled or ep.count >= self.max_close_steps, min_count=self.min_close_steps
            )
            return self._move(p, R, ep.close_goal, R_goal, CLOSED)
        return None


class LiftExpert(ScriptedExpert):
    """Lift: grasp the cube and raise it (the task's ``lift``: 15 cm on Lift)."""

    task = "Lift"
    #: max translation per step while lifting, scaled units (None: ``max_speed``)
    lift_speed: float | None = None

    def _policy(
        self, p: np.ndarray, R: np.ndarray, width: float, objects: np.ndarray
    ) -> np.ndarray:
        cube = objects[0]
        if self.ep.anchor is None:
            self.ep.anchor = cube[:3].copy()
        a = self._pick(p, R, width, cube, grasp_dz=0.005)
        if a is not None:
            return a
        if p[2] > self.ep.anchor[2] + 0.03 and self._retry_if_dropped(p, cube[:3]):
            return self._policy(p, R, width, objects)
        R_goal = down_rotation(self.ep.closing_angle or 0.0)
        goal = self.ep.anchor + np.array([0.0, 0.0, self.spec.lift])
        grip = CLOSED
        if self.ep.failure == "early_release":
            # lets go before lifting: open in place, then lift the empty hand
            if self.ep.count < 8:
                self._advance(False)
                return self._move(p, R, p, R_goal, OPEN)
            grip = OPEN
        return self._move(p, R, goal, R_goal, grip, speed=self.lift_speed)


class StackExpert(ScriptedExpert):
    """Stack: grasp cube A, carry it above cube B, lower it onto B and let go."""

    task = "Stack"

    def _policy(
        self, p: np.ndarray, R: np.ndarray, width: float, objects: np.ndarray
    ) -> np.ndarray:
        cube_a, cube_b = objects[0], objects[1]
        ep = self.ep
        a = self._pick(p, R, width, cube_a, grasp_dz=0.005)
        if a is not None:
            return a
        R_goal = down_rotation(ep.closing_angle or 0.0)
        top_b = cube_b[:3] + np.array([0.0, 0.0, 0.025 + 0.02])  # B half size + A half size
        carry_z = top_b[2] + 0.06
        grip = self._carry_grip(p, cube_a[:3])
        if grip is None:
            return self._policy(p, R, width, objects)
        if ep.phase == 3:  # lift
            goal = np.array([p[0], p[1], carry_z])
            if ep.anchor is None:
                ep.anchor = p.copy()
            goal[:2] = ep.anchor[:2]
            self._advance(abs(goal[2] - p[2]) < 0.015)
            return self._move(p, R, goal, R_goal, grip)
        # the cube's offset in the hand: place the cube (not the TCP) above B
        hold = np.clip(p - cube_a[:3], -0.03, 0.03)
        if ep.phase == 4:  # carry above B
            goal = top_b + hold + np.array([0.0, 0.0, 0.06])
            err = goal - p
            self._advance(np.linalg.norm(err[:2]) < 0.006 and abs(err[2]) < 0.02)
            return self._move(p, R, goal, R_goal, grip)
        if ep.phase == 5:  # lower onto B
            goal = top_b + hold + np.array([0.0, 0.0, 0.006])
            err = goal - p
            self._advance((np.linalg.norm(err) < 0.005) or ep.count > 40)
            return self._move(p, R, goal, R_goal, grip)
        if ep.phase == 6:  # release
            self._advance(True, min_count=10)
            return self._move(p, R, p, R_goal, OPEN)
        goal = top_b + hold + np.array([0.0, 0.0, 0.08])  # retreat
        return self._move(p, R, goal, R_goal, OPEN)


class PickPlaceCanExpert(ScriptedExpert):
    """PickPlaceCan: grasp the can, carry it over its compartment of the left bin, drop it in."""

    task = "PickPlaceCan"

    def _policy(
        self, p: np.ndarray, R: np.ndarray, width: float, objects: np.ndarray
    ) -> np.ndarray:
        can, target = objects[0], objects[1].copy()
        # aim at the compartment's corner region nearest the robot (the centre is ~0.86 m out)
        target[:2] -= (0.06, 0.07)
        ep = self.ep
        a = self._pick(p, R, width, can, grasp_dz=0.01)
        if a is not None:
            return a
        R_goal = down_rotation(ep.closing_angle or 0.0)
        carry_z = target[2] + 0.22
        grip = self._carry_grip(p, can[:3])
        if grip is None:
            return self._policy(p, R, width, objects)
        if ep.phase == 3:  # lift straight up
            if ep.anchor is None:
                ep.anchor = p.copy()
            goal = np.array([ep.anchor[0], ep.anchor[1], carry_z])
            self._advance(abs(goal[2] - p[2]) < 0.02)
            return self._move(p, R, goal, R_goal, grip)
        hold = np.clip(p - can[:3], -0.03, 0.03)
        if ep.phase == 4:  # carry over the compartment
            goal = np.array([target[0], target[1], carry_z]) + np.array([hold[0], hold[1], 0.0])
            err = goal - p
            self._advance(np.linalg.norm(err[:2]) < 0.01 and abs(err[2]) < 0.03)
            return self._move(p, R, goal, R_goal, grip)
        if ep.phase == 5:  # lower until the can is a few cm above the bin floor
            goal = np.array([target[0], target[1], target[2] + 0.13]) + np.array(
                [hold[0], hold[1], 0.0]
            )
            self._advance(abs(goal[2] - p[2]) < 0.01 or ep.count > 40)
            return self._move(p, R, goal, R_goal, grip)
        if ep.phase == 6:  # release
            self._advance(True, min_count=8)
            return self._move(p, R, p, R_goal, OPEN)
        goal = np.array([p[0], p[1], carry_z])  # retreat up
        return self._move(p, R, goal, R_goal, OPEN)


#: The expert classes by name (what :attr:`xembody.tasks.TaskSpec.expert` names).
EXPERT_CLASSES: dict[str, type[ScriptedExpert]] = {
    cls.__name__: cls for cls in (LiftExpert, StackExpert, PickPlaceCanExpert)
}
#: task -> its expert class, from the task table
EXPERTS: dict[str, type[ScriptedExpert]] = {
    name: EXPERT_CLASSES[spec.expert] for name, spec in TASKS.items() if spec.expert is not None
}


def make_expert(
    task: str, seed: int | None = None, *, failure_fraction: float = 0.0, action_noise: float = 0.0
) -> ScriptedExpert:
    """The scripted expert of ``task``, seeded. Call ``reset()`` at each episode start."""
    get_task(task)
    if task not in EXPERTS:
        raise ConfigError(f"task {task!r}: no scripted expert; experts exist for {sorted(EXPERTS)}")
    return EXPERTS[task](
        seed, failure_fraction=failure_fraction, action_noise=action_noise, task=task
    )


def expert_wins(env: Any, seeds: int, expert: ScriptedExpert | None = None) -> int:
    """In how many of the episodes seeded ``0 .. seeds - 1`` the scripted ``expert`` (default: the
    task's, seed 0) succeeds on ``env`` (an :class:`~xembody.envs.env.XEmbodyEnv`) within the
    task's horizon."""
    expert = expert or make_expert(env.task.name, seed=0)
    wins = 0
    for seed in range(seeds):
        obs, _ = env.reset(seed=seed)
        expert.reset()
        info: dict[str, Any] = {}
        for _ in range(env.task.horizon):
            obs, _, done, truncated, info = env.step(expert.act(obs))
            if done or truncated:
                break
        wins += bool(info.get("success", False))
    return wins


__all__ = [
    "EXPERTS",
    "EXPERT_CLASSES",
    "LiftExpert",
    "PickPlaceCanExpert",
    "ScriptedExpert",
    "StackExpert",
    "down_rotation",
    "expert_wins",
    "make_expert",
]
