"""Worker thread budgets: N workers share the cores; the parent's environment is put back."""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor

import pytest

from xembody._threads import THREAD_VARIABLES, thread_budget, threads_per_worker, worker_threads


def _child_environment() -> dict[str, str | None]:
    return {k: os.environ.get(k) for k in (*THREAD_VARIABLES, "LP_NUM_THREADS")}


def test_budget_splits_the_cores() -> None:
    assert threads_per_worker(2, cores=2) == 1 and threads_per_worker(2, cores=8) == 4
    assert threads_per_worker(4, cores=2) == 1  # never below one
    one = thread_budget(2, cores=2)
    assert one["LP_NUM_THREADS"] == "0"  # one thread: llvmpipe rasterizes in the calling thread
    assert all(one[k] == "1" for k in THREAD_VARIABLES)
    four = thread_budget(2, cores=8)
    assert four["LP_NUM_THREADS"] == "4" and four["OMP_NUM_THREADS"] == "4"


def test_spawned_workers_inherit_it_and_the_parent_gets_its_own_back(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    for key in (*THREAD_VARIABLES, "LP_NUM_THREADS"):
        monkeypatch.delenv(key, raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")  # the user's choice is kept
    before = dict(os.environ)
    with (
        worker_threads(2, cores=2) as set_here,
        ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool,
    ):
        seen = pool.submit(_child_environment).result()
    assert "OMP_NUM_THREADS" not in set_here
    assert seen["OMP_NUM_THREADS"] == "3" and seen["OPENBLAS_NUM_THREADS"] == "1"
    assert seen["LP_NUM_THREADS"] == "0"
    assert dict(os.environ) == before
