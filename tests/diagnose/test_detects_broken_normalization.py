"""The diagnostic must see broken normalization: one robot's ``dy`` sign-flipped in the dataset.

Real robosuite demonstrations (panda and ur5e, Lift, scripted expert) go through the consumer path
twice: once built correctly, once with panda's ``dy`` negated in the builder's numeric conversion.
On the broken dataset the pooled policy's ``dy`` error on ur5e's held-out episodes is clearly
larger than with the correct dataset and than the single-robot policy's. (Lift's cube is placed
within a few centimetres of the base's x axis, so ``dy`` is small and the effect is moderate.)
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from xembody.collect.collector import CollectConfig, collect
from xembody.collect.worker import WorkerOptions
from xembody.diagnose.experiment import DiagnoseConfig, DiagnoseResult, run_diagnostic

ROBOTS = ("panda", "ur5e")
DY = 1


@pytest.fixture(scope="module")
def raw(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("diag_raw")
    options = WorkerOptions(cameras=(), failure_fraction=0.0, record_sim_state=False)
    config = CollectConfig(
        tasks=("Lift",), robots=ROBOTS, episodes=12, sessions=6, workers=1, out=str(out),
        options=options, seed=11,
    )  # fmt: skip
    collect(config, progress=False)
    return out


def _build(raw: Path, data_dir: Path) -> None:
    from xembody.rlds import plan
    from xembody.rlds.build import build

    plan._CACHE.clear()  # a patched conversion must not be served from the per-process cache
    build(raw, data_dir=data_dir, configs=["all", *ROBOTS], image_size=16)
    plan._CACHE.clear()


def _flip_panda_dy() -> Any:
    from xembody.rlds import plan
    from xembody.rlds.convert import ConvertedEpisode

    original = plan.convert_numeric

    def patched(config: Any, episode: Any, rotation: str = "rpy") -> ConvertedEpisode:
        out = original(config, episode, rotation)
        if config.name != "panda":
            return out
        action = out.action.copy()
        action[:, DY] *= -1
        return dataclasses.replace(out, action=action)

    return patched


def _diagnose(data_dir: Path, out: Path, raw: Path) -> DiagnoseResult:
    config = DiagnoseConfig(
        task="Lift", robots=ROBOTS, steps=800, batch_size=128, seed=0, data_dir=str(data_dir),
        out=str(out), closed_loop=False, raw=str(raw),
    )  # fmt: skip
    return run_diagnostic(config)


def _dy_mse(result: DiagnoseResult, run: str, robot: str) -> float:
    return next(r for r in result.runs if r.name == run).mse[robot][DY]


@pytest.fixture(scope="module")
def results(
    raw: Path, tmp_path_factory: pytest.TempPathFactory
) -> tuple[DiagnoseResult, DiagnoseResult]:
    good_dir, bad_dir = tmp_path_factory.mktemp("good"), tmp_path_factory.mktemp("bad")
    _build(raw, good_dir)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("xembody.rlds.plan.convert_numeric", _flip_panda_dy())
        _build(raw, bad_dir)
    return (
        _diagnose(good_dir, good_dir / "results", raw),
        _diagnose(bad_dir, bad_dir / "results", raw),
    )


def test_flipped_dy_makes_pooling_hurt_the_partner(
    results: tuple[DiagnoseResult, DiagnoseResult],
) -> None:
    good, bad = results
    single = _dy_mse(bad, "ur5e", "ur5e")
    pooled_good = _dy_mse(good, "pooled", "ur5e")
    pooled_bad = _dy_mse(bad, "pooled", "ur5e")
    # Pooling with a partner whose dy is mirrored costs ur5e clearly more dy error than pooling
    # with the same partner correctly normalized, and more than ur5e alone.
    assert pooled_bad > 2.0 * pooled_good, (pooled_bad, pooled_good)
    assert pooled_bad > single, (pooled_bad, single)
    # The single-robot ur5e policy does not see panda's data: identical in both builds.
    assert single == pytest.approx(_dy_mse(good, "ur5e", "ur5e"), rel=1e-6)


def test_outputs_written(results: tuple[DiagnoseResult, DiagnoseResult], tmp_path: Path) -> None:
    good, _ = results
    out = Path(good.config.out)
    for name in ("diagnose.json", "diagnose.txt", "diagnose.png"):
        assert (out / name).stat().st_size > 0
    assert "pooled (pooled)" in (out / "diagnose.txt").read_text()
    assert np.isfinite([v.ratio for v in good.offline_verdicts]).all()


def test_alignment_report_on_real_demonstrations(
    results: tuple[DiagnoseResult, DiagnoseResult],
) -> None:
    """On real Lift demonstrations (scripted expert, both robots): the environment tracks the
    commanded motion (gain ~1, high correlation, at most one step late), every successful
    demonstration closes the gripper, and the gripper reads wider open than closed on the cube."""
    good, bad = results
    report = good.alignment
    assert report is not None
    assert [r.robot for r in report.robots] == list(ROBOTS)
    for r in report.robots:
        assert 0.8 <= r.gain <= 1.2 and r.correlation > 0.9 and r.lag <= 1, r
        assert r.grasped_episodes == r.episodes > 0, r
        assert r.open_gap_mm > r.closed_gap_mm > 0, r
        assert np.all(np.isfinite(r.grasp_offset_mean_mm)), r
    (pair,) = report.pairs
    # panda's mirrored dy in the broken build is a dy action-distribution misalignment
    assert bad.alignment is not None
    assert bad.alignment.pairs[0].action_w1[DY] > pair.action_w1[DY]
    assert report.largest and report.largest in (Path(good.config.out) / "diagnose.txt").read_text()
