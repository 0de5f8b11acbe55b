"""Thread budgets of worker processes, so that N workers share the cores instead of fighting.

Each numeric library a process loads starts its own pool of threads, sized to the whole machine:
numpy's OpenBLAS, torch's OpenMP, numba, TensorFlow, and Mesa's software renderer (llvmpipe,
which rasterizes a frame over its threads and waits for the slowest). One process alone uses them
well; N worker processes each with a machine-sized pool put N times as many threads on the cores,
and every fork-join waits on threads the scheduler has parked behind another worker's.

The rule: each of N workers on a machine with C cores gets ``max(1, C // N)`` threads in every
library (:func:`thread_budget`). With one thread, llvmpipe rasterizes in the rendering thread
itself (``LP_NUM_THREADS=0``). The libraries read their variables when they load, so
:func:`worker_threads` sets them while the worker processes start and puts the parent's back
afterwards; a variable the user set is left as it is. :func:`worker_pool` is the process pool
every parallel stage uses: spawned processes (never forked: the parent may run TensorFlow or
torch), all started at once with their budget.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import Any

#: the libraries' thread-count variables (llvmpipe's is set apart: 0 means "no extra threads")
THREAD_VARIABLES = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMEXPR_NUM_THREADS",
    "NUMBA_NUM_THREADS",
    "TF_NUM_INTRAOP_THREADS",
    "TF_NUM_INTEROP_THREADS",
)


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the OS tells it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def threads_per_worker(workers: int, cores: int | None = None) -> int:
    """``max(1, cores // workers)``: each worker's share of the cores."""
    return max(1, (available_cores() if cores is None else cores) // max(1, workers))


def thread_budget(workers: int, cores: int | None = None) -> dict[str, str]:
    """The environment variables that give each of ``workers`` processes its share of threads."""
    n = threads_per_worker(workers, cores)
    budget = dict.fromkeys(THREAD_VARIABLES, str(n))
    budget["LP_NUM_THREADS"] = "0" if n == 1 else str(n)
    return budget


@contextlib.contextmanager
def worker_threads(workers: int, cores: int | None = None) -> Iterator[dict[str, str]]:
    """Within the block, processes started from this one inherit :func:`thread_budget`
    (variables already set are kept); the block yields what it set."""
    budget = {k: v for k, v in thread_budget(workers, cores).items() if k not in os.environ}
    os.environ.update(budget)
    try:
        yield budget
    finally:
        for key in budget:
            os.environ.pop(key, None)


def _started() -> None:
    """A no-op task: submitting one makes the pool start another process."""


def worker_pool(
    workers: int, initializer: Callable[..., Any] | None = None, initargs: tuple[Any, ...] = ()
) -> ProcessPoolExecutor:
    """A pool of ``workers`` spawned processes, all started now, each with its share of the
    cores (:func:`thread_budget`); ``initializer(*initargs)`` runs in each as it starts. Use it
    as a context manager (``with worker_pool(2) as pool``), which shuts it down."""
    import multiprocessing as mp

    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=mp.get_context("spawn"),
        initializer=initializer,
        initargs=initargs,
    )
    with worker_threads(workers):  # each submit starts a process while none is idle
        for _ in range(workers):
            pool.submit(_started)
    return pool


__all__ = [
    "THREAD_VARIABLES",
    "available_cores",
    "thread_budget",
    "threads_per_worker",
    "worker_pool",
    "worker_threads",
]
