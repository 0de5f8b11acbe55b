"""``xembody export minari`` with the real ``minari`` package: a collected ``xdemo/panda`` written
as a Minari dataset, read back by ``minari.load_dataset``, equal to ``tfds.load`` to 1e-6, and
its recovered environment the xembody one, with the dataset's spaces."""

from __future__ import annotations

import contextlib
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("minari")


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    from xembody.collect.collector import CollectConfig, collect
    from xembody.collect.worker import WorkerOptions
    from xembody.rlds.build import build
    from xembody.rlds.minari_export import export_minari

    work = tmp_path_factory.mktemp("minari")
    options = WorkerOptions(cameras=(), failure_fraction=0.0)
    collect(
        CollectConfig(
            tasks=("Lift",), robots=("panda",), episodes=3, sessions=3, workers=1,
            out=str(work / "raw"), options=options, seed=5,
        ),
        progress=False,
    )  # fmt: skip
    build(work / "raw", data_dir=work / "tfds", configs=["panda"], progress=False)
    err = io.StringIO()  # not a terminal: the progress lines
    with contextlib.redirect_stderr(err):
        summary = export_minari(
            "xdemo/panda", work / "minari", data_dir=work / "tfds", split="all", progress=True
        )
    return {"work": work, "summary": summary, "err": err.getvalue()}


def test_progress_is_one_line_per_tenth(exported: dict[str, Any]) -> None:
    lines = exported["err"].splitlines()
    assert [line.split(" ep)")[0] for line in lines] == [
        "export minari: reading: 33% (1/3", "export minari: reading: 66% (2/3",
        "export minari: reading: 100% (3/3",
    ], lines  # fmt: skip


def test_load_dataset_reads_what_tfds_load_reads(exported: dict[str, Any]) -> None:
    import minari
    import tensorflow_datasets as tfds

    work, summary = exported["work"], exported["summary"]
    assert summary.dataset_id == "xembody/xdemo-panda-all-v3"
    os.environ["MINARI_DATASETS_PATH"] = str(work / "minari")
    try:
        dataset = minari.load_dataset(summary.dataset_id)
        episodes = list(dataset.iterate_episodes())
        sampled = dataset.sample_episodes(len(episodes))
    finally:
        os.environ.pop("MINARI_DATASETS_PATH")
    assert dataset.total_episodes == 3 == len(episodes)
    by_steps = {}
    for ep in tfds.as_numpy(tfds.load("xdemo/panda", split="all", data_dir=str(work / "tfds"))):
        steps = list(ep["steps"])
        meta = ep["episode_metadata"]
        state = np.stack([s["observation"]["state"] for s in steps] + [meta["final_state"]])
        action = np.stack([s["action"] for s in steps])
        by_steps[state.tobytes()[:64]] = (state, action, steps, meta)
    assert len(by_steps) == 3
    for ep in [*episodes, *sampled]:
        state, action, steps, meta = by_steps[ep.observations["state"].tobytes()[:64]]
        np.testing.assert_allclose(ep.observations["state"], state, atol=1e-6)
        np.testing.assert_allclose(ep.actions, action, atol=1e-6)
        assert ep.observations["state"].shape[0] == ep.actions.shape[0] + 1  # T + 1 observations
        np.testing.assert_allclose(
            ep.observations["joint_state"][:-1],
            np.stack([s["observation"]["joint_state"] for s in steps]),
            atol=1e-6,
        )
        assert bool(ep.terminations[-1]) == bool(steps[-1]["is_terminal"])
        assert not ep.terminations[:-1].any() and not ep.truncations[:-1].any()
        assert np.abs(ep.actions[-1, :6]).max() > 0  # the executed last motion, no placeholder
    card = work / "minari" / summary.dataset_id / "embodiment.json"
    assert json.loads(card.read_text())["name"] == "xdemo/panda"


def test_recover_environment_is_the_xembody_env_with_the_datasets_spaces(
    exported: dict[str, Any],
) -> None:
    import minari

    work, summary = exported["work"], exported["summary"]
    os.environ["MINARI_DATASETS_PATH"] = str(work / "minari")
    try:
        dataset = minari.load_dataset(summary.dataset_id)
        env = dataset.recover_environment()
    finally:
        os.environ.pop("MINARI_DATASETS_PATH")
    try:
        assert env.spec is not None and env.spec.id == "xembody/Lift-Panda-v0"
        assert env.observation_space == dataset.observation_space
        assert env.action_space == dataset.action_space
        obs, _ = env.reset(seed=0)
        assert dataset.observation_space.contains(obs)
        for action in next(dataset.iterate_episodes()).actions[:5]:
            obs, *_ = env.step(action)
            assert dataset.observation_space.contains(obs)
    finally:
        env.close()


def test_a_bad_split_is_refused(tmp_path: Path) -> None:
    from xembody.errors import DatasetError
    from xembody.rlds.minari_export import export_minari

    with pytest.raises(DatasetError, match="--split: expected one of train, val, test, all"):
        export_minari("xdemo/panda", tmp_path, data_dir=tmp_path, split="mini")
