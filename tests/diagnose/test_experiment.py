"""The experiment's plan, budget, one-hot arm, alignment report, outcomes and low-data transfer,
on a tiny synthetic dataset (panda, ur5e; few steps; one rollout per cell)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from xembody.diagnose.data import load_episodes
from xembody.diagnose.experiment import (
    DiagnoseConfig,
    DiagnoseResult,
    budget_steps,
    default_chunk,
    onehot_vector,
    run_diagnostic,
    training_plan,
    with_onehot,
)
from xembody.diagnose.failures import OUTCOMES
from xembody.errors import ConfigError, DatasetError

ROBOTS = ("panda", "ur5e")


def _config(data_dir: Path, out: Path, **kw: Any) -> DiagnoseConfig:
    base: dict[str, Any] = {
        "task": "Lift", "robots": ROBOTS, "steps": 20, "batch_size": 16, "eval_rollouts": 1,
        "data_dir": str(data_dir), "out": str(out), "obs_noise": 0.0,
    }  # fmt: skip
    base.update(kw)
    return DiagnoseConfig(**base)


def test_plan_has_the_onehot_arm_and_the_low_data_pairs() -> None:
    names = [p.name for p in training_plan(("a", "b", "c"), onehot=True)]
    assert names == ["a", "b", "c", "pooled", "pooled+onehot", "all-but-a", "all-but-b",
                     "all-but-c"]  # fmt: skip
    two = training_plan(("a", "b"))  # leave-one-out of two: the other robot's data alone
    assert [(p.name, p.train_robots, p.eval_robots) for p in two][2:] == [
        ("pooled", ("a", "b"), ("a", "b")), ("all-but-a", ("b",), ("a",)),
        ("all-but-b", ("a",), ("b",)),
    ]  # fmt: skip
    low = training_plan(("a", "b"), onehot=True, target_episodes=5)
    assert [(p.name, p.target, p.eval_robots) for p in low] == [
        ("a-K5", "a", ("a",)), ("pooled-K5-a", "a", ("a",)), ("pooled+onehot-K5-a", "a", ("a",)),
        ("b-K5", "b", ("b",)), ("pooled-K5-b", "b", ("b",)), ("pooled+onehot-K5-b", "b", ("b",)),
    ]  # fmt: skip


def test_budget_steps() -> None:
    assert budget_steps("steps", 1000, 5000, 2500.0) == 1000
    assert budget_steps("epochs", 1000, 5000, 2500.0) == 2000  # twice the data, twice the steps
    assert budget_steps("epochs", 1000, 1, 2500.0) == 1
    with pytest.raises(ConfigError, match="budget"):
        budget_steps("bogus", 1000, 1, 1.0)


def test_chunk_defaults_to_the_tasks() -> None:
    """Stack's policies predict 8-step chunks unless told (single-step ones fail it); Lift's 1."""
    from xembody.cli import build_parser

    assert (default_chunk("Stack"), default_chunk("Lift"), default_chunk("PickPlaceCan")) == (
        8,
        1,
        1,
    )
    assert DiagnoseConfig(task="Stack").policy_chunk == 8
    assert DiagnoseConfig(task="Stack", chunk=1).policy_chunk == 1
    assert DiagnoseConfig(task="Lift").policy_chunk == 1
    parser = build_parser()
    for argv, chunk in (
        (["--task", "Stack"], 8),
        (["--task", "Stack", "--chunk", "2"], 2),
        ([], 1),
    ):
        args = parser.parse_args(["diagnose", *argv])
        assert DiagnoseConfig(task=args.task, chunk=args.chunk).policy_chunk == chunk


def test_onehot_features_follow_the_robot_order() -> None:
    from xembody.diagnose.data import Transitions

    data = Transitions(np.zeros((3, 2), np.float32), np.zeros((3, 7), np.float32),
                       np.array(["b", "a", "b"]), np.arange(3))  # fmt: skip
    out = with_onehot(data, ("a", "b"))
    np.testing.assert_array_equal(out.obs[:, 2:], [[0, 1], [1, 0], [0, 1]])
    np.testing.assert_array_equal(onehot_vector("b", ("a", "b")), [0, 1])


@pytest.fixture(scope="module")
def result(data_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> DiagnoseResult:
    out = tmp_path_factory.mktemp("exp_out")
    seen: list[dict] = []
    from xembody.diagnose import train

    original = train.train_bc

    def spy(*args: Any, **kw: Any) -> Any:
        if not seen:  # the report is on disk before the first policy trains
            seen.append(json.loads((out / "diagnose.json").read_text()))
        return original(*args, **kw)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(train, "train_bc", spy)
        res = run_diagnostic(_config(data_dir, out, budget="epochs"))
    assert seen and seen[0]["runs"] == [] and seen[0]["alignment"]["pairs"]
    return res


def test_runs_budget_and_onehot(result: DiagnoseResult) -> None:
    runs = {r.name: r for r in result.runs}
    assert list(runs) == ["panda", "ur5e", "pooled", "pooled+onehot", "all-but-panda",
                          "all-but-ur5e"]  # fmt: skip
    # leave-one-out of two robots: the other one's data, rolled out on the robot left out
    assert runs["all-but-panda"].train_episodes == runs["ur5e"].train_episodes
    assert set(runs["all-but-panda"].success) == {"panda"}
    mean_single = np.mean([runs["panda"].num_transitions, runs["ur5e"].num_transitions])
    for run in result.runs:  # epochs budget: steps proportional to the data
        assert run.steps == max(1, round(20 * run.num_transitions / mean_single))
        assert run.epochs == pytest.approx(run.steps * 16 / run.num_transitions)
    assert runs["pooled"].steps > max(runs["panda"].steps, runs["ur5e"].steps)
    assert runs["pooled+onehot"].onehot and not runs["pooled"].onehot
    assert runs["pooled+onehot"].train_episodes == runs["pooled"].train_episodes
    assert len(result.onehot_verdicts) == 2 and len(result.verdicts) == 2


def test_outcomes_counted_per_run_and_robot(result: DiagnoseResult) -> None:
    for run in result.runs:
        assert set(run.failures) == set(run.success)
        for robot, counts in run.failures.items():
            assert list(counts) == list(OUTCOMES)
            assert sum(counts.values()) == 1 == len(run.rollouts[robot])
            assert counts["success"] == run.success[robot].successes
    text = result.table()
    assert "closed-loop outcomes" in text and "not reached" in text
    assert "one-hot arm, panda:" in text


def test_alignment_report_in_json_and_table(result: DiagnoseResult, data_dir: Path) -> None:
    out = Path(result.config.out)
    doc = json.loads((out / "diagnose.json").read_text())  # strict JSON: no NaN
    assert doc["config"]["budget"] == "epochs"
    assert doc["config"]["chunk"] == 1  # recorded resolved: Lift's default
    assert [r["steps"] for r in doc["runs"]] == [r.steps for r in result.runs]
    report = doc["alignment"]
    assert [r["robot"] for r in report["robots"]] == list(ROBOTS)
    for r in report["robots"]:  # the successful train episodes of xdemo/all, all with a grasp
        eps = load_episodes("xdemo/all", "train", data_dir=data_dir, embodiments=[r["robot"]],
                            successful_only=True)  # fmt: skip
        assert r["episodes"] == r["grasped_episodes"] == len(eps)
        starts = np.mean([e.state[0, :3] for e in eps], axis=0)
        np.testing.assert_allclose(r["start_tcp_mm"], 1000 * starts, rtol=1e-6)
    ((a, b),) = [(p["a"], p["b"]) for p in report["pairs"]]
    assert (a, b) == ROBOTS
    assert report["largest"] in (out / "diagnose.txt").read_text()
    assert "misalignment" in report["largest"]


def test_low_data_transfer(data_dir: Path, tmp_path: Path) -> None:
    res = run_diagnostic(_config(data_dir, tmp_path, target_episodes=2, closed_loop=False))
    runs = {r.name: r for r in res.runs}
    full = {r: len(load_episodes(f"xdemo/{r}", "train", data_dir=data_dir, successful_only=True))
            for r in ROBOTS}  # fmt: skip
    assert runs["panda-K2"].train_episodes == {"panda": 2}
    assert runs["pooled-K2-panda"].train_episodes == {"panda": 2, "ur5e": full["ur5e"]}
    assert runs["pooled+onehot-K2-ur5e"].train_episodes == {"panda": full["panda"], "ur5e": 2}
    assert all(r.steps == 20 for r in res.runs)  # the default budget: equal steps
    assert [v.robot for v in res.offline_verdicts] == list(ROBOTS)
    # the single and the pooled policy see the same K target episodes: the first in episode order
    single = load_episodes("xdemo/panda", "train", data_dir=data_dir, successful_only=True)
    pooled = load_episodes("xdemo/all", "train", data_dir=data_dir, embodiments=["panda"],
                           successful_only=True)  # fmt: skip
    assert [e.episode_id for e in single[:2]] == [e.episode_id for e in pooled[:2]]
    assert "the others on all of theirs" in res.table()
    # the setting: K target episodes plus a fixed number of each other robot's
    capped = run_diagnostic(_config(data_dir, tmp_path / "cap", target_episodes=2,
                                    episodes_per_robot=3, closed_loop=False, onehot=False))  # fmt: skip
    runs = {r.name: r for r in capped.runs}
    assert runs["pooled-K2-panda"].train_episodes == {"panda": 2, "ur5e": 3}
    assert "the others on their first 3" in capped.table()
    with pytest.raises(DatasetError, match=r"xdemo/panda train.*at least 999"):
        run_diagnostic(_config(data_dir, tmp_path / "x", target_episodes=999, closed_loop=False))


def test_several_training_seeds_per_policy(data_dir: Path, tmp_path: Path) -> None:
    """``seeds=2``: every policy trains with seeds 3 and 4; a cell counts both policies' rollouts
    (on the same episode seeds) and keeps each one's rate; the MSE is the mean of the two."""
    from xembody.diagnose import train

    original, seeds = train.train_bc, []

    def spy(data: Any, spec: Any, config: Any, **kw: Any) -> Any:
        seeds.append(config.seed)
        return original(data, spec, config, **kw)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(train, "train_bc", spy)
        res = run_diagnostic(_config(data_dir, tmp_path, seed=3, seeds=2, onehot=False))
        one = run_diagnostic(_config(data_dir, tmp_path / "one", seed=3, onehot=False))
    assert seeds[:10] == [3, 4] * 5 and seeds[10:] == [3] * 5
    for run, single_seed in zip(res.runs, one.runs, strict=True):
        for robot, p in run.success.items():
            assert p.trials == 2 == len(run.rollouts[robot]) == sum(run.failures[robot].values())
            assert len(run.seed_success[robot]) == 2
            assert p.successes == sum(round(x) for x in run.seed_success[robot])
            # the first seed's policy is the one-seed run's: same weights, same rollouts
            assert run.seed_success[robot][0] == single_seed.seed_success[robot][0]
        # the mean of two policies' MSE differs from the first one's alone
        assert run.mse != single_seed.mse
    assert "2 training seeds per policy (3-4)" in res.table()


def test_two_workers_give_the_serial_results(
    result: DiagnoseResult, data_dir: Path, tmp_path: Path
) -> None:
    """Training and rollouts over 2 worker processes: diagnose.json equal to the serial run's in
    every number (the MSE, every rollout's phases), only ``workers`` and ``out`` differ."""
    parallel = run_diagnostic(_config(data_dir, tmp_path, budget="epochs", workers=2))
    a, b = json.loads(result.to_json()), json.loads(parallel.to_json())
    for doc in (a, b):
        doc["config"].pop("workers")
        doc["config"].pop("out")
    assert a == b
    assert (tmp_path / "diagnose.txt").read_text() == (
        Path(result.config.out) / "diagnose.txt"
    ).read_text()
    assert not list(tmp_path.glob(".xembody-policies-*"))  # the workers' data files are gone


def test_kinds_trains_only_the_kinds_asked_for(data_dir: Path, tmp_path: Path) -> None:
    res = run_diagnostic(_config(data_dir, tmp_path, kinds=("single",), closed_loop=False))
    assert [(r.name, r.kind) for r in res.runs] == [("panda", "single"), ("ur5e", "single")]
    assert res.verdicts == () and res.offline_verdicts == ()  # a verdict needs pooled as well
    assert json.loads((tmp_path / "diagnose.json").read_text())["config"]["kinds"] == ["single"]
    for bad in (("single", "pooledd"), ()):
        with pytest.raises(ConfigError, match="kinds: expected a non-empty subset of single"):
            run_diagnostic(_config(data_dir, tmp_path / "bad", kinds=bad))
