"""Replay a recorded episode and check that its joint trajectory is reproduced.

Two independent checks:

* **state replay** — the recorded MuJoCo model (``sim/model_xml``) is loaded with plain MuJoCo,
  every recorded ``sim/qpos`` is set and propagated (``mj_forward``), and the arm's joints are read
  back by name: this proves the simulator state, the joint names and ``joint_positions`` agree.
* **action replay** — the environment is reset with the episode's seed and the recorded common
  actions are executed again: this proves the recording is reproducible from its seed and actions.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from xembody.collect.recording import Episode, read_episode, read_header
from xembody.errors import RecordingError


@dataclass(frozen=True)
class ReplayReport:
    file: str
    episode_id: int
    steps: int
    state_max_error: float  # rad, sim-state replay vs recorded joint_positions
    action_max_error: float  # rad, action replay vs recorded joint_positions and final/
    state_tolerance: float = 1e-9
    action_tolerance: float = 1e-4

    @property
    def ok(self) -> bool:
        return (
            self.state_max_error <= self.state_tolerance
            and self.action_max_error <= self.action_tolerance
        )

    def summary(self) -> str:
        verdict = "reproduced" if self.ok else "NOT reproduced"
        return (
            f"{self.file} episode_{self.episode_id} ({self.steps} steps): {verdict}; "
            f"state replay max |dq| = {self.state_max_error:.2e} rad (tol {self.state_tolerance:g}), "
            f"action replay max |dq| = {self.action_max_error:.2e} rad (tol {self.action_tolerance:g})"
        )


ARM_JOINT_PREFIX = "robot0_"  # robosuite's arm joints (its gripper joints start with gripper0_)


def _arm_qpos_addresses(model: Any, episode: Episode) -> list[int]:
    """qpos addresses of the recorded ``joint_names`` in the recorded MuJoCo model.

    By name first: exact, or the model's ``<prefix>_<name>`` / ``<prefix>:<name>``. When a name
    has no match (the registry names panda's joints ``panda_joint1..7``, robosuite
    ``robot0_joint1..7``), by position instead: the arm joints are the model's hinge and slide
    joints named ``robot0_*`` in model order, and config joint ``i`` is the ``i``-th of them.
    """
    import mujoco

    joint_names = list(episode.meta.joint_names)
    names = [model.joint(i).name for i in range(model.njnt)]
    by_name: list[int] = []
    for joint in joint_names:
        match = [
            i for i, n in enumerate(names) if n == joint or n.endswith(("_" + joint, ":" + joint))
        ]
        if not match:
            break
        by_name.append(match[0])
    if len(by_name) == len(joint_names):
        return [int(model.jnt_qposadr[i]) for i in by_name]
    moving = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
    arm = [
        i
        for i, n in enumerate(names)
        if n.startswith(ARM_JOINT_PREFIX) and model.jnt_type[i] in moving
    ]
    if len(arm) < len(joint_names):
        missing = joint_names[len(by_name)]
        raise RecordingError(
            f"{episode.source}, episode_{episode.meta.episode_id}, field 'joint_names': "
            f"joint {missing!r} not in the recorded model, and mapping by position needs "
            f"{len(joint_names)} hinge/slide joints named {ARM_JOINT_PREFIX}* but the model has "
            f"{len(arm)} ({[names[i] for i in arm]})"
        )
    return [int(model.jnt_qposadr[i]) for i in arm[: len(joint_names)]]


def _state_replay(episode: Episode) -> float:
    import mujoco

    if episode.sim_model_xml is None or episode.sim_qpos is None:
        raise RecordingError(
            f"{episode.source}, episode_{episode.meta.episode_id}, field 'sim': no simulator "
            "state recorded (collect with simulator state to replay)"
        )
    model = mujoco.MjModel.from_xml_string(episode.sim_model_xml)
    data = mujoco.MjData(model)
    addr = _arm_qpos_addresses(model, episode)
    q = np.empty_like(episode.joint_positions)
    for t, qpos in enumerate(episode.sim_qpos):
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        q[t] = data.qpos[addr]
    return float(np.max(np.abs(q - episode.joint_positions)))


def _action_replay(episode: Episode) -> float:
    from xembody.envs import make

    env = make(episode.meta.task, episode.meta.robot, obs_mode="lowdim", start=episode.meta.start)
    try:
        env.reset(seed=episode.meta.seed)
        inner = env.unwrapped
        q = [inner.joint_state().astype(np.float64)]
        # every action; the last one reaches the recording's final pose (final/), if it has one
        actions = episode.common_action if episode.has_final_pose else episode.common_action[:-1]
        for action in actions:
            env.step(action.astype(np.float32))
            q.append(inner.joint_state().astype(np.float64))
    finally:
        env.close()
    recorded = episode.joint_positions
    if episode.final_joint_positions is not None:
        recorded = np.concatenate([recorded, episode.final_joint_positions[None]])
    return float(np.max(np.abs(np.stack(q) - recorded)))


def replay(path: str | Path, episode_id: int | None = None) -> list[ReplayReport]:
    """Replay one episode (or every episode) of a recording file.

    Every requested episode is read (and validated) before any is simulated, so a bad episode is
    reported at once as a :class:`RecordingError` naming the file, the episode and the field.
    """
    header = read_header(path)
    ids = header.episode_ids if episode_id is None else (int(episode_id),)
    if not ids:
        raise RecordingError(f"{path}: no episodes in the file")
    episodes = [read_episode(path, i, images=False, sim=True) for i in ids]
    return [
        ReplayReport(str(path), i, e.num_steps, _state_replay(e), _action_replay(e))
        for i, e in zip(ids, episodes, strict=True)
    ]


__all__ = ["ReplayReport", "replay"]
