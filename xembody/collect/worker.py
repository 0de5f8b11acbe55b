"""Record one episode: the scripted expert acting in ``xembody.envs``, saved in native form.

Runs inside a worker process with its own simulator and GL context; environments are cached per
(task, robot) and reused with soft resets.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from xembody.collect.recording import Episode, EpisodeMeta, RecordingWriter
from xembody.collect.schedule import EpisodeJob

PARTS_DIR = ".parts"
EXPERT_NAME = "xembody.envs.experts/v1"


@dataclass(frozen=True)
class WorkerOptions:
    image_size: int = 128
    cameras: tuple[str, ...] = ("image", "wrist_image")
    failure_fraction: float = 0.15
    record_sim_state: bool = True
    #: how each arm is placed at reset (``xembody.tasks.START_MODES``)
    start: str = "canonical"


@dataclass(frozen=True)
class JobResult:
    job: EpisodeJob
    part: str
    steps: int
    success: bool
    seconds: float


def part_path(out: Path, job: EpisodeJob) -> Path:
    return Path(out) / PARTS_DIR / job.session_key / f"episode_{job.episode_id}.h5"


_ENVS: dict[tuple[str, str, int, tuple[str, ...], str], Any] = {}


def _env(task: str, robot: str, options: WorkerOptions) -> Any:
    key = (task, robot, options.image_size, options.cameras, options.start)
    if key not in _ENVS:
        from xembody.envs import make

        if options.cameras:
            _ENVS[key] = make(
                task,
                robot,
                image_size=options.image_size,
                cameras=options.cameras,
                start=options.start,
            )
        else:
            _ENVS[key] = make(task, robot, obs_mode="lowdim", start=options.start)
    return _ENVS[key]


def record_episode(job: EpisodeJob, out: str, options: WorkerOptions) -> JobResult:
    """Run one seeded expert episode and write it to its part file (atomically)."""
    from xembody.envs import make_expert

    start = time.perf_counter()
    env = _env(job.task, job.robot, options)
    inner = env.unwrapped
    # the cameras the robot has (Fetch's wrist_image is zeros: not recorded)
    cameras = inner.recorded_cameras
    expert = make_expert(job.task, seed=job.seed, failure_fraction=options.failure_fraction)
    expert.reset()
    obs, info = env.reset(seed=job.seed)
    q, qd, grip, raw, common, reward, objs, qpos, qvel = ([] for _ in range(9))
    frames: dict[str, list[np.ndarray]] = {c: [] for c in cameras}
    success = terminated = False
    while True:
        q.append(inner.joint_state())
        qd.append(inner.joint_velocities())
        grip.append(inner.gripper_qpos())
        objs.append(np.asarray(obs["object_state"], dtype=np.float64))
        sim_qpos, sim_qvel = inner.sim_state()
        qpos.append(sim_qpos)
        qvel.append(sim_qvel)
        for c in cameras:
            frames[c].append(obs[c])
        action = np.asarray(expert.act(obs), dtype=np.float64)
        obs, r, term, trunc, info = env.step(action.astype(np.float32))
        common.append(action)
        raw.append(np.asarray(info["raw_action"], dtype=np.float64))
        reward.append(float(r))
        success = success or bool(info["success"])
        if term or trunc:
            terminated = bool(term)
            break
    # the pose the last action reached: its executed motion (no observation step of its own)
    final_q, final_grip = inner.joint_state(), inner.gripper_qpos()
    final_objects = np.asarray(obs["object_state"], dtype=np.float64)
    T = len(q)
    meta = EpisodeMeta(
        robot=job.robot,
        task=job.task,
        session=job.session,
        episode_id=job.episode_id,
        joint_names=tuple(inner.robot.config.joint_names),
        control_hz=float(inner.robot.config.control_hz),
        instruction=inner.language_instruction,
        seed=job.seed,
        success=success,
        terminated=terminated,
        expert=EXPERT_NAME,
        start=inner.start,
    )
    episode = Episode(
        meta=meta,
        joint_positions=np.stack(q),
        joint_velocities=np.stack(qd),
        gripper_qpos=np.stack(grip),
        raw_action=np.stack(raw),
        common_action=np.stack(common),
        timestamps=np.arange(T, dtype=np.float64) / meta.control_hz,
        reward=np.asarray(reward),
        object_state=np.stack(objs),
        images={c: np.stack(v) for c, v in frames.items()},
        sim_qpos=np.stack(qpos) if options.record_sim_state else None,
        sim_qvel=np.stack(qvel) if options.record_sim_state else None,
        sim_model_xml=inner.model_xml() if options.record_sim_state else None,
        final_joint_positions=np.asarray(final_q, dtype=np.float64),
        final_gripper_qpos=np.asarray(final_grip, dtype=np.float64),
        final_object_state=final_objects,
    )
    path = part_path(Path(out), job)
    writer = RecordingWriter(
        path, robot=job.robot, task=job.task, session=job.session, overwrite=True
    )
    with writer:
        writer.append(episode)
    return JobResult(job, str(path), T, success, time.perf_counter() - start)


__all__ = ["PARTS_DIR", "JobResult", "WorkerOptions", "part_path", "record_episode"]
