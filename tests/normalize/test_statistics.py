"""Streaming statistics against numpy on the concatenated data; JSON round trip."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xembody.errors import DatasetError, RecordingError, UnknownEmbodimentError
from xembody.normalize import DatasetStatistics, RunningStatistics, StatisticsAccumulator

LEVELS = [0.0, 0.01, 0.1, 0.5, 0.9, 0.99, 1.0]


@st.composite
def batches(draw: st.DrawFn) -> list[np.ndarray]:
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    n_batches = draw(st.integers(1, 12))
    scale = 10.0 ** draw(st.floats(-4, 4))
    shift = draw(st.floats(-100, 100))
    kind = draw(st.sampled_from(["normal", "heavy", "discrete", "constant"]))
    out = []
    for _ in range(n_batches):
        n = int(rng.integers(1, 300))
        if kind == "normal":
            x = rng.normal(size=(n, 3))
        elif kind == "heavy":
            x = rng.standard_cauchy(size=(n, 3))
        elif kind == "discrete":
            x = rng.integers(-3, 4, size=(n, 3)).astype(np.float64)
        else:
            x = np.ones((n, 3))
        out.append(x * scale + shift)
    return out


def check_against_numpy(rs: RunningStatistics, X: np.ndarray) -> None:
    assert rs.count == X.shape[0]
    np.testing.assert_allclose(rs.mean, X.mean(axis=0), rtol=1e-9, atol=1e-9 * np.abs(X).max())
    np.testing.assert_allclose(rs.std, X.std(axis=0), rtol=1e-7, atol=1e-7 * np.abs(X).max())
    np.testing.assert_array_equal(rs.min, X.min(axis=0))
    np.testing.assert_array_equal(rs.max, X.max(axis=0))
    bound = rs.quantile_error_bound()
    span = X.max(axis=0) - X.min(axis=0)
    # the stated bound: one bin width, below 2 * span / (bins - 2) (or float resolution)
    tiny = np.abs(X).max(axis=0) * 2.0**-59
    assert np.all(bound <= np.maximum(2 * span / (rs.bins - 2), tiny))
    err = np.abs(rs.quantile(LEVELS) - np.quantile(X, LEVELS, axis=0))
    assert np.all(err <= bound), (err, bound)


@settings(max_examples=60, deadline=None)
@given(batches(), st.sampled_from([32, 1024]))
def test_streaming_matches_numpy_on_concatenated_data(parts: list[np.ndarray], bins: int) -> None:
    rs = RunningStatistics(3, bins=bins)
    for x in parts:
        rs.update(x)
    check_against_numpy(rs, np.concatenate(parts))


@settings(max_examples=30, deadline=None)
@given(batches(), batches())
def test_merge_equals_one_stream(a: list[np.ndarray], b: list[np.ndarray]) -> None:
    ra, rb = RunningStatistics(3, bins=256), RunningStatistics(3, bins=256)
    for x in a:
        ra.update(x)
    for x in b:
        rb.update(x)
    merged = ra.copy()
    merged.merge(rb)
    check_against_numpy(merged, np.concatenate(a + b))
    other = rb.copy()
    other.merge(ra)
    np.testing.assert_allclose(other.mean, merged.mean, rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(other.quantile(LEVELS), merged.quantile(LEVELS), rtol=0, atol=0)


def test_quantile_bound_is_tight_enough_for_scaled_actions() -> None:
    rng = np.random.default_rng(0)
    rs = RunningStatistics(7)
    for _ in range(50):
        rs.update(np.clip(rng.normal(scale=0.3, size=(200, 7)), -1, 1))
    assert np.all(rs.quantile_error_bound() <= 2.0**-11)  # span 2 over 8192 bins


def make_accumulator() -> tuple[
    StatisticsAccumulator, dict[str, list[tuple[np.ndarray, np.ndarray]]]
]:
    rng = np.random.default_rng(5)
    acc = StatisticsAccumulator()
    data: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {"panda": [], "ur5e": []}
    for name, offset in (("panda", 0.0), ("ur5e", 0.3)):
        for _ in range(4):
            n = int(rng.integers(5, 40))
            a = np.clip(rng.normal(offset, 0.2, size=(n - 1, 7)), -1, 1)
            s = rng.normal(offset, 0.1, size=(n, 8))
            acc.add_episode(name, a, s)
            data[name].append((a, s))
    return acc, data


def test_per_embodiment_and_pooled_statistics(tmp_path: Path) -> None:
    acc, data = make_accumulator()
    stats = acc.result(metadata={"action_scaling": {"translation_bound_m": 0.05}})
    for name, eps in data.items():
        A = np.concatenate([a for a, _ in eps])
        S = np.concatenate([s for _, s in eps])
        e = stats[name]
        assert e.num_transitions == A.shape[0] and e.num_trajectories == 4
        np.testing.assert_allclose(e.action.mean, A.mean(0), atol=1e-12)
        np.testing.assert_allclose(e.state.std, S.std(0), atol=1e-12)
        bound = np.array(e.action.quantile_error_bound)
        assert np.all(np.abs(np.array(e.action.q99) - np.quantile(A, 0.99, axis=0)) <= bound)
    A_all = np.concatenate([a for eps in data.values() for a, _ in eps])
    pooled = stats["all"]
    assert pooled.num_transitions == A_all.shape[0] and pooled.num_trajectories == 8
    np.testing.assert_allclose(pooled.action.mean, A_all.mean(0), atol=1e-12)
    np.testing.assert_array_equal(pooled.action.min, A_all.min(0))

    d = json.loads(stats.to_json())
    assert set(d) == {"schema", "quantiles", "metadata", "embodiments", "all"}
    entry = d["embodiments"]["panda"]
    assert set(entry) == {"action", "state", "num_transitions", "num_trajectories"}
    keys = {
        "mean",
        "std",
        "min",
        "max",
        "q01",
        "q99",
        "p01",
        "p99",
        "quantile_error_bound",
        "count",
    }
    # the action entry also records the embodiment's action_mask (default: all dims commanded)
    assert set(entry["action"]) == keys | {"mask"} and len(entry["state"]["mean"]) == 8
    assert entry["action"]["mask"] == [True] * 7 and set(entry["state"]) == keys
    assert entry["action"]["p01"] == entry["action"]["q01"]

    path = stats.save(tmp_path / "sub" / "dataset_statistics.json")
    assert [p.name for p in path.parent.iterdir()] == ["dataset_statistics.json"]  # no temp left
    again = DatasetStatistics.load(path)
    assert again.to_dict() == stats.to_dict()


def test_parallel_workers_merge_to_the_same_result() -> None:
    acc, data = make_accumulator()
    w1, w2 = StatisticsAccumulator(), StatisticsAccumulator()
    for name, eps in data.items():
        for i, (a, s) in enumerate(eps):
            (w1 if i % 2 else w2).add_episode(name, a, s)
    w1.merge(w2)
    r1, r0 = w1.result().to_dict(), acc.result().to_dict()
    assert r1["all"]["num_transitions"] == r0["all"]["num_transitions"]
    np.testing.assert_allclose(r1["all"]["action"]["mean"], r0["all"]["action"]["mean"], atol=1e-14)
    np.testing.assert_allclose(r1["all"]["state"]["q01"], r0["all"]["state"]["q01"], atol=1e-12)


def test_statistics_errors(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match=r"statistics: no episodes were added"):
        StatisticsAccumulator().result()
    with pytest.raises(DatasetError, match=r"statistics: no data was added \(count is 0\)"):
        _ = RunningStatistics(2).mean
    acc, _ = make_accumulator()
    with pytest.raises(
        RecordingError, match=r"action: expected shape \(\.\.\., 7\), found \(3, 6\)"
    ):
        acc.add_episode("panda", np.zeros((3, 6)), np.zeros((4, 8)))
    with pytest.raises(
        RecordingError, match=r"state: expected finite numbers, found nan at index \(0, 2\)"
    ):
        acc.add_episode("panda", np.zeros((3, 7)), np.array([[0, 0, np.nan, 0, 0, 0, 1, 0]] * 4))
    with pytest.raises(
        UnknownEmbodimentError, match=r"unknown embodiment 'pandaa' \(did you mean 'panda'\?\)"
    ):
        acc.result()["pandaa"]
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": 1, "embodiments": {}}')
    with pytest.raises(DatasetError, match=r"bad.json: missing field 'all'"):
        DatasetStatistics.load(bad)
    bad.write_text("{not json")
    with pytest.raises(DatasetError, match=r"bad.json: not valid JSON"):
        DatasetStatistics.load(bad)
