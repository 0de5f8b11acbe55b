"""The small synthetic build the rlds tests compare against (one config, tiny recordings), and
the helpers that read builds back and break one on purpose."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from xembody.rlds.synthetic import write_synthetic_recordings
from xembody.robots.registry import load_registry

CONFIG, SESSIONS, EPISODES, STEPS, IMAGE = "panda", 3, 2, 5, 8


def write_raw(raw: Path) -> Path:
    """The tiny synthetic recordings both builds read."""
    write_synthetic_recordings(
        raw, [load_registry()[CONFIG]], sessions=SESSIONS, episodes=EPISODES, steps=STEPS,
        image_size=12,
    )  # fmt: skip
    return raw


def plain_build(raw: Path, data: Path) -> Path:
    """The non-Beam build of ``raw`` into ``data``."""
    from xembody.rlds.build import build

    build(raw, data_dir=data, configs=[CONFIG], image_size=IMAGE)
    return data


def read_all(data_dir: Path) -> dict[str, dict[str, Any]]:
    """``{split: {episode_id: {feature path: array (T, ...) or scalar}}}`` via ``tfds.load``."""
    import tensorflow_datasets as tfds

    builder = tfds.builder(f"xdemo/{CONFIG}", data_dir=str(data_dir))
    out: dict[str, dict[str, Any]] = {}
    for split in builder.info.splits:
        episodes: dict[str, Any] = {}
        for ep in tfds.load(f"xdemo/{CONFIG}", data_dir=str(data_dir), split=split):
            flat = {f"md/{k}": v.numpy() for k, v in ep["episode_metadata"].items()}
            steps = list(ep["steps"].as_numpy_iterator())
            for key in leaves(steps[0]):
                flat[key] = np.stack([leaves(s)[key] for s in steps])
            episodes[flat["md/episode_id"].decode()] = flat
        out[split] = episodes
    return out


def leaves(tree: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a/b": value}`` for the nested ``{"a": {"b": value}}`` (an episode's steps, features)."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            flat.update(leaves(value, f"{prefix}{key}/"))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def assert_same_examples(a: dict[str, Any], b: dict[str, Any]) -> None:
    assert sorted(a) == sorted(b)
    for split in a:
        assert sorted(a[split]) == sorted(b[split]), split  # same episodes, any order
        for episode_id, features in a[split].items():
            other = b[split][episode_id]
            assert sorted(features) == sorted(other)
            for key, value in features.items():
                np.testing.assert_array_equal(value, other[key], err_msg=f"{episode_id} {key}")


def fail_make_example(
    monkeypatch: pytest.MonkeyPatch, failure: BaseException, at: int = 3
) -> dict[str, int]:
    """Make ``xdemo.make_example`` raise ``failure`` on its ``at``-th call (an in-process build
    calls the patched function); returns the call counter ``{"n": calls}``."""
    from xembody.rlds import xdemo

    real = xdemo.make_example
    calls = {"n": 0}

    def failing(job: Any, options: Any) -> Any:
        calls["n"] += 1
        if calls["n"] == at:
            raise failure
        return real(job, options)

    monkeypatch.setattr(xdemo, "make_example", failing)
    return calls
