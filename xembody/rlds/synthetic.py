"""Synthetic native recordings: smooth random joint trajectories within a robot's limits.

For tests and benchmarks of the recording format and the ``xdemo`` builder without a simulator.
Joint trajectories are sums of slow sinusoids kept inside the middle 60 % of every joint range;
the gripper opens and closes once; images are small smooth colour patterns that change per step
(the third-person camera ``agentview``, and ``robot0_eye_in_hand`` for robots with a wrist
camera). Everything is deterministic in ``seed``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TypedDict, Unpack

import numpy as np

from xembody.collect.recording import Episode, EpisodeMeta, RecordingWriter, recording_path
from xembody.robots.config import RobotConfig

THIRD_PERSON_CAMERA = "agentview"
WRIST_CAMERA = "robot0_eye_in_hand"


def synthetic_episode(
    config: RobotConfig,
    *,
    task: str = "lift",
    session: int = 0,
    episode_id: int = 0,
    steps: int = 20,
    image_size: int | None = 16,
    seed: int = 0,
    instruction: str | None = None,
    success: bool = True,
    wrist: bool | None = None,
    final: bool = True,
) -> Episode:
    """One episode of ``steps`` steps for ``config`` (see the module docstring).

    ``wrist``: record the eye-in-hand camera (default: ``config.has_wrist_camera``). ``final``:
    record the pose the last action reached (``final/``, the joints one step later on the same
    curve); without it the recording is like a format 1 one or an ingested source.
    """
    rng = np.random.default_rng([seed, session, episode_id, steps])
    limits = np.asarray(config.joint_limits, dtype=np.float64)  # (dof, 2)
    lo, hi = limits[:, 0], limits[:, 1]
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * 0.6
    t = np.arange(steps, dtype=np.float64) / config.control_hz  # (T,)
    freq = rng.uniform(0.03, 0.15, size=(2, config.dof))
    phase = rng.uniform(0, 2 * np.pi, size=(2, config.dof))
    wave = 0.6 * np.sin(2 * np.pi * freq[0] * t[:, None] + phase[0])
    wave += 0.4 * np.sin(2 * np.pi * freq[1] * t[:, None] + phase[1])
    t_final = steps / config.control_hz
    wave_final = 0.6 * np.sin(2 * np.pi * freq[0] * t_final + phase[0])
    wave_final += 0.4 * np.sin(2 * np.pi * freq[1] * t_final + phase[1])
    q = mid + half * wave  # (T, dof)
    q_final = mid + half * wave_final  # (dof,)
    qd = np.gradient(q, t, axis=0) if steps > 1 else np.zeros_like(q)
    g = config.gripper
    n_grip = len(g.joint_names)
    closing = (np.arange(steps) >= steps // 2).astype(np.float64)  # open, then closed
    g0 = g.qpos_open + (g.qpos_closed - g.qpos_open) * closing  # (T,)
    gripper_qpos = np.repeat(g0[:, None], n_grip, axis=1)  # (T, G)
    raw_action = np.concatenate([qd, (2 * closing - 1)[:, None]], axis=1)  # (T, dof + 1)
    common_action = np.clip(rng.normal(0, 0.2, size=(steps, 7)), -1, 1)
    common_action[:, 6] = 1.0 - closing
    object_state = np.concatenate([q[:, :3] * 0.1, np.ones((steps, 1))], axis=1)  # (T, 4)
    reward = closing * (1.0 if success else 0.0)
    images: dict[str, np.ndarray] = {}
    if image_size:
        with_wrist = config.has_wrist_camera if wrist is None else wrist
        cameras = [THIRD_PERSON_CAMERA] + ([WRIST_CAMERA] if with_wrist else [])
        yy, xx = np.mgrid[0:image_size, 0:image_size]
        for c, camera in enumerate(cameras):
            base = xx[None] * 7 + yy[None] * 3 + np.arange(steps)[:, None, None] * 5 + c * 40
            frames = np.stack([base, base * 2 + 17, 255 - base], axis=-1) % 256
            images[camera] = frames.astype(np.uint8)  # (T, H, W, 3)
    meta = EpisodeMeta.for_robot(
        config,
        task=task,
        session=session,
        episode_id=episode_id,
        instruction=instruction if instruction is not None else f"{task.replace('_', ' ')}",
        seed=seed,
        success=success,
        terminated=success,
        expert="synthetic",
    )
    return Episode(
        meta=meta,
        joint_positions=q,
        joint_velocities=qd,
        gripper_qpos=gripper_qpos,
        raw_action=raw_action,
        common_action=common_action,
        timestamps=t,
        reward=reward,
        object_state=object_state,
        images=images,
        sim_qpos=np.concatenate([q, gripper_qpos], axis=1),
        sim_qvel=np.concatenate([qd, np.zeros_like(gripper_qpos)], axis=1),
        sim_model_xml=f"<mujoco model='{config.name}'/>",
        final_joint_positions=q_final if final else None,
        final_gripper_qpos=gripper_qpos[-1] if final else None,
        final_object_state=np.concatenate([q_final[:3] * 0.1, [1.0]]) if final else None,
    )


class EpisodeOptions(TypedDict, total=False):
    """The options of :func:`synthetic_episode` that :func:`write_synthetic_recordings` passes to
    every episode (the defaults of :func:`synthetic_episode`)."""

    steps: int
    image_size: int | None
    seed: int
    wrist: bool | None
    final: bool


def write_synthetic_recordings(
    raw_dir: str | os.PathLike[str],
    configs: Sequence[RobotConfig],
    *,
    tasks: Sequence[str] = ("lift",),
    sessions: int = 2,
    episodes: int = 2,
    **options: Unpack[EpisodeOptions],
) -> list[Path]:
    """Write ``sessions`` files of ``episodes`` episodes per (robot, task); return their paths.

    ``options`` (:class:`EpisodeOptions`) go to every :func:`synthetic_episode`; the even
    episodes succeed."""
    paths: list[Path] = []
    for config in configs:
        for task in tasks:
            for session in range(sessions):
                path = recording_path(raw_dir, config.name, task, session)
                with RecordingWriter(
                    path, robot=config.name, task=task, session=session, overwrite=True
                ) as writer:
                    for episode_id in range(episodes):
                        writer.append(
                            synthetic_episode(
                                config,
                                task=task,
                                session=session,
                                episode_id=episode_id,
                                success=episode_id % 2 == 0,
                                **options,
                            )
                        )
                paths.append(path)
    return paths


__all__ = [
    "THIRD_PERSON_CAMERA",
    "WRIST_CAMERA",
    "EpisodeOptions",
    "synthetic_episode",
    "write_synthetic_recordings",
]
