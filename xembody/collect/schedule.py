"""What to collect: episode jobs in round-robin order, each with its own deterministic seed.

Each task is collected across all robots before the next; within a task, robots alternate
episode by episode, so an interrupted run leaves every robot with about the same count. A job's
seed depends only on (base seed, robot, task, session, episode id), never on the number of
workers or the order jobs finish in, so the same command always records the same episodes.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from xembody.collect.recording import episode_key, session_key
from xembody.errors import ConfigError


@dataclass(frozen=True)
class EpisodeJob:
    task: str
    robot: str
    session: int
    episode_id: int
    seed: int

    @property
    def key(self) -> str:
        """``<robot>/<task>/session_<k>/episode_<id>`` (the recording's episode key)."""
        return episode_key(self.robot, self.task, self.session, self.episode_id)

    @property
    def session_key(self) -> str:
        """``<robot>/<task>/session_<k>`` (the recording's session key)."""
        return session_key(self.robot, self.task, self.session)


def job_seed(base_seed: int, robot: str, task: str, session: int, episode_id: int) -> int:
    words = [base_seed, zlib.crc32(robot.encode()), zlib.crc32(task.encode()), session, episode_id]
    return int(np.random.SeedSequence(words).generate_state(1, dtype=np.uint32)[0])


def episodes_per_session(episodes: int, sessions: int) -> list[int]:
    """Split ``episodes`` over ``sessions`` as evenly as possible (earlier sessions get extras)."""
    if sessions < 1:
        raise ConfigError(f"--sessions: expected an integer >= 1, found {sessions}")
    if episodes < sessions:
        raise ConfigError(
            f"--episodes: expected at least one episode per session ({sessions}), found {episodes}"
        )
    base, extra = divmod(episodes, sessions)
    return [base + (1 if k < extra else 0) for k in range(sessions)]


def plan_jobs(
    tasks: list[str], robots: list[str], *, episodes: int, sessions: int, seed: int
) -> list[EpisodeJob]:
    """All jobs, round-robin: task-major, then episode index, then robot."""
    if not tasks:
        raise ConfigError("--task: expected at least one task name, found none")
    if not robots:
        raise ConfigError("--robots: expected at least one robot name, found none")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ConfigError(f"--seed: expected an integer >= 0, found {seed!r}")
    counts = episodes_per_session(episodes, sessions)
    slots = [(s, e) for s, n in enumerate(counts) for e in range(n)]
    jobs = []
    for task in tasks:
        for session, ep in slots:
            for robot in robots:
                jobs.append(
                    EpisodeJob(task, robot, session, ep, job_seed(seed, robot, task, session, ep))
                )
    return jobs


__all__ = ["EpisodeJob", "episodes_per_session", "job_seed", "plan_jobs"]
