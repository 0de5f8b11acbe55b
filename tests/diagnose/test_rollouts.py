"""Parallel closed-loop rollouts give exactly the serial results for the same seeds."""

from __future__ import annotations

import pytest
import torch

from xembody.diagnose.evaluate import RolloutJob, RolloutPool
from xembody.diagnose.models import PolicySpec, make_policy
from xembody.errors import ConfigError

OBS_DIM = 22 + 2  # Lift's policy features + a one-hot of two robots


@pytest.fixture(scope="module")
def model() -> torch.nn.Module:
    torch.manual_seed(3)
    m = make_policy(PolicySpec(obs_dim=OBS_DIM, hidden=32))
    with torch.no_grad():  # large enough outputs that the arm moves
        m.net[-1].weight.mul_(20.0)  # type: ignore[index,union-attr]
    return m.eval()


JOBS = (
    RolloutJob("Lift", "panda", rollouts=3, seed=0, extra=(1.0, 0.0), horizon=25),
    RolloutJob("Lift", "ur5e", rollouts=2, seed=0, extra=(0.0, 1.0), horizon=25),
)


def test_parallel_rollouts_equal_serial(model: torch.nn.Module) -> None:
    with RolloutPool(1) as serial:
        a = serial.run(model, JOBS)
    ticks: list[int] = []
    with RolloutPool(2) as parallel:
        b = parallel.run(model, JOBS, progress=lambda: ticks.append(1))
    assert len(ticks) == 5
    assert [len(x) for x in a] == [3, 2]
    assert a == b  # every field of every rollout, exactly
    distances = [p.min_distance_mm for p in a[0]]
    assert len(set(distances)) == 3, distances  # the seeds differ: the check is not vacuous
    assert all(p.steps == 25 for row in a for p in row)  # horizon reached (no success)


def test_the_seed_changes_the_rollouts(model: torch.nn.Module) -> None:
    job = JOBS[0]
    with RolloutPool(1) as serial:
        (first,) = serial.run(model, [job])
        (other,) = serial.run(
            model, [RolloutJob(job.task, job.robot, 1, seed=1, extra=job.extra, horizon=25)]
        )
        (again,) = serial.run(model, [job])
    assert first == again
    assert other[0] != first[0]


def test_workers_must_be_positive() -> None:
    with pytest.raises(ConfigError, match="workers"):
        RolloutPool(0)


def test_a_traced_expert_rollout_is_classified_a_success() -> None:
    """trace_rollout keeps every step (T + 1 observations, T actions); run_rollout classifies the
    same episode from it."""
    import xembody.envs as xe
    from xembody.diagnose.evaluate import make_eval_env, run_rollout, trace_rollout

    env = make_eval_env("Lift", "panda", None, 80, "canonical")
    expert = xe.make_expert("Lift", seed=0)
    trace = trace_rollout(env, expert.act, env_seed=1000)
    assert trace.success
    assert len(trace.tcp) == len(trace.obj) == len(trace.width) == len(trace.actions) + 1
    assert trace.obj[-1, 2] - trace.obj[0, 2] > 0.01  # the cube went up
    expert = xe.make_expert("Lift", seed=0)
    assert run_rollout(env, expert.act, env_seed=1000).outcome == "success"
    env.close()
