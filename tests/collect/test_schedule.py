"""The collection schedule: round-robin order and order-independent seeds."""

from __future__ import annotations

import pytest

from xembody.collect.schedule import episodes_per_session, job_seed, plan_jobs
from xembody.errors import ConfigError


def test_round_robin_task_major_then_robot_alternating() -> None:
    jobs = plan_jobs(["Lift", "Stack"], ["panda", "ur5e"], episodes=4, sessions=2, seed=0)
    assert len(jobs) == 2 * 2 * 4
    assert [j.task for j in jobs[:8]] == ["Lift"] * 8  # every robot's Lift before any Stack
    assert [j.robot for j in jobs[:4]] == ["panda", "ur5e", "panda", "ur5e"]
    keys = [j.key for j in jobs]
    assert len(set(keys)) == len(keys)


def test_seeds_depend_only_on_identity() -> None:
    a = plan_jobs(["Lift"], ["panda", "ur5e"], episodes=6, sessions=3, seed=7)
    b = plan_jobs(["Lift"], ["ur5e", "panda"], episodes=6, sessions=3, seed=7)
    assert {j.key: j.seed for j in a} == {j.key: j.seed for j in b}
    assert len({j.seed for j in a}) == len(a)
    assert job_seed(7, "panda", "Lift", 0, 0) != job_seed(8, "panda", "Lift", 0, 0)


def test_episode_split_over_sessions() -> None:
    assert episodes_per_session(10, 3) == [4, 3, 3]
    with pytest.raises(ConfigError, match="at least one episode per session"):
        episodes_per_session(2, 3)
    with pytest.raises(ConfigError, match="--sessions: expected an integer >= 1"):
        episodes_per_session(2, 0)
