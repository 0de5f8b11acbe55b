"""The diagnostic's data path: the successful-only filter, no placeholder targets, the action clip."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from xembody.diagnose.data import load_episodes, load_transitions, transitions_from_episodes
from xembody.diagnose.evaluate import clip_action
from xembody.robots import load_registry


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from xembody.rlds.build import build
    from xembody.rlds.synthetic import write_synthetic_recordings

    root = tmp_path_factory.mktemp("diag_data")
    # 6 sessions of 4 episodes; even episode ids succeed, odd ones fail
    write_synthetic_recordings(
        root / "raw", [load_registry()["panda"]], sessions=6, episodes=4, steps=8, image_size=None
    )
    build(root / "raw", data_dir=root / "tfds", configs=["panda"], image_size=8, progress=False)
    return root / "tfds"


def _episode_success(data_dir: Path, split: str) -> list[bool]:
    import tensorflow_datasets as tfds

    ds = tfds.load("xdemo/panda", split=split, data_dir=str(data_dir), download=False)
    return [bool(e["episode_metadata"]["success"].numpy()) for e in ds]


def test_successful_only_keeps_exactly_the_successful_episodes(data_dir: Path) -> None:
    flags = _episode_success(data_dir, "train")
    assert any(flags) and not all(flags)
    every = load_transitions("xdemo/panda", "train", data_dir=data_dir)
    good = load_transitions("xdemo/panda", "train", data_dir=data_dir, successful_only=True)
    assert every.num_episodes == len(flags)
    assert good.num_episodes == sum(flags)
    assert 0 < len(good) < len(every)


def test_every_executed_step_is_a_training_target(data_dir: Path) -> None:
    """An xdemo 3.0.0 build stores the executed motion on every step, the last one too (in Lift
    the lift that ends the episode): every step is trained on. An older build's last action is a
    zero-motion placeholder (trained on, it teaches "stop" at the final state): left out."""
    episodes = load_episodes("xdemo/panda", "train", data_dir=data_dir)
    assert all(e.last_executed and e.action[-1, :6].any() for e in episodes)
    data = transitions_from_episodes(episodes, chunk=2)
    assert len(data) == sum(e.acted for e in episodes) == sum(len(e) for e in episodes)
    np.testing.assert_array_equal(data.actions[:, :7], np.concatenate([e.action for e in episodes]))
    # a chunk ends on the episode's last action, repeated
    last = np.cumsum([len(e) for e in episodes]) - 1
    np.testing.assert_array_equal(data.actions[last, 7:], data.actions[last, :7])

    old = [replace(e, last_executed=False) for e in episodes]  # as a 2.0.0 build reads
    data = transitions_from_episodes(old, chunk=2)
    assert len(data) == sum(len(e) - 1 for e in episodes)
    np.testing.assert_array_equal(
        data.actions[:, :7], np.concatenate([e.action[:-1] for e in episodes])
    )
    last = np.cumsum([len(e) - 1 for e in episodes]) - 1
    np.testing.assert_array_equal(data.actions[last, 7:], data.actions[last, :7])


def test_the_alignment_report_measures_the_training_targets_not_the_placeholder(
    data_dir: Path,
) -> None:
    from xembody.diagnose.alignment import alignment_report
    from xembody.diagnose.experiment import alignment_inputs

    episodes = load_episodes("xdemo/panda", "train", data_dir=data_dir)
    inputs = alignment_inputs({"panda": episodes})
    assert [len(a) for a in inputs["panda"][2]] == [len(e) for e in episodes]
    report = alignment_report(inputs)
    targets = transitions_from_episodes(episodes).actions
    np.testing.assert_allclose(report.robots[0].action_mean, targets.mean(0), atol=1e-6)

    old = [replace(e, last_executed=False) for e in episodes]  # as a 2.0.0 build reads
    inputs = alignment_inputs({"panda": old})
    assert [len(a) for a in inputs["panda"][2]] == [len(e) - 1 for e in episodes]
    report = alignment_report(inputs)
    np.testing.assert_allclose(
        report.robots[0].action_mean, transitions_from_episodes(old).actions.mean(0), atol=1e-6
    )
    with_placeholder = np.concatenate([e.action for e in old]).mean(0)
    assert not np.allclose(report.robots[0].action_mean[:3], with_placeholder[:3], atol=1e-6)


def test_missing_dataset_is_named_and_nothing_is_created(tmp_path: Path) -> None:
    from xembody.errors import DatasetError

    with pytest.raises(DatasetError, match="xdemo/panda"):
        load_transitions("xdemo/panda", "train", data_dir=tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_clip_action_matches_the_environment_bounds() -> None:
    a = np.array([[2.0, -3.0, 0.5, 1.5, -1.5, 0.0, 1.7], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.2]])
    out = clip_action(a)
    np.testing.assert_array_equal(out[0], [1.0, -1.0, 0.5, 1.0, -1.0, 0.0, 1.0])
    assert out[1, 6] == 0.0
    assert a[0, 0] == 2.0  # the input is not modified


def test_episode_order_is_numeric_by_session_then_episode() -> None:
    from xembody.diagnose.data import episode_order

    ids = ["panda/lift/session_10/episode_0", "panda/lift/session_2/episode_11",
           "panda/lift/session_2/episode_3", "panda/lift/session_0/episode_7"]  # fmt: skip
    assert sorted(ids, key=episode_order) == [ids[3], ids[2], ids[1], ids[0]]
