"""Collect scripted demonstrations across robots into native recordings, resumably.

Every episode is recorded by a worker process into its own part file
(``<out>/.parts/<robot>/<task>/session_<k>/episode_<id>.h5``, written atomically) and entered in
the manifest; once all episodes of a session are finished they are merged into
``<out>/<robot>/<task>/session_<k>.h5`` (again through a temporary file and ``os.replace``). A
killed run therefore loses at most the episodes in flight, never leaves a corrupt file, and a
re-run collects only what is missing.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from xembody.collect.manifest import EpisodeRecord, Manifest
from xembody.collect.recording import EPISODE_PATTERN, read_header, recording_path
from xembody.collect.schedule import EpisodeJob, plan_jobs
from xembody.collect.worker import PARTS_DIR, JobResult, WorkerOptions, part_path, record_episode
from xembody.errors import ConfigError, RecordingError


@dataclass(frozen=True)
class CollectConfig:
    tasks: tuple[str, ...] = ("Lift",)
    robots: tuple[str, ...] = ("panda", "ur5e", "kinova3")
    episodes: int = 50  # per robot and task
    sessions: int = 5
    workers: int = 2
    out: str = "data/raw"
    options: WorkerOptions = field(default_factory=WorkerOptions)
    seed: int = 0


@dataclass(frozen=True)
class CollectSummary:
    recorded: int
    skipped: int
    successes: dict[str, tuple[int, int]]  # robot/task -> (successes, episodes) over the manifest
    files: tuple[str, ...]
    seconds: float
    steps: int


def _merge_session(out: Path, session_key: str, job_ids: list[int]) -> Path:
    """Fold finished part files (and any existing session file) into the session file."""
    import h5py

    target = _session_file(out, session_key)
    parts_dir = out / PARTS_DIR / session_key
    tmp = target.with_name(target.name + ".merge.tmp")
    sources: list[Path] = []
    if target.exists():
        read_header(target)  # refuses a corrupt file instead of silently dropping it
        sources.append(target)
    sources += [parts_dir / f"episode_{i}.h5" for i in sorted(job_ids)]
    target.parent.mkdir(parents=True, exist_ok=True)
    written: set[str] = set()
    with h5py.File(tmp, "w") as dst:
        for src_path in sources:
            if not src_path.exists():
                continue
            with h5py.File(src_path, "r") as src:
                if not dst.attrs:
                    for k, v in src.attrs.items():
                        dst.attrs[k] = v
                for name in src:
                    if EPISODE_PATTERN.match(name) and name not in written:
                        src.copy(src[name], dst, name=name)
                        written.add(name)
    os.replace(tmp, target)
    shutil.rmtree(parts_dir, ignore_errors=True)
    return target


def collect(config: CollectConfig, *, progress: bool = True) -> CollectSummary:
    """Collect every planned episode that the manifest does not list as finished yet."""
    import time

    from xembody._progress import progress_bar

    if config.workers < 1:
        raise ConfigError(f"--workers: expected an integer >= 1, found {config.workers}")
    if not 0.0 <= config.options.failure_fraction <= 1.0:
        raise ConfigError(
            f"--failure-fraction: expected a number in [0, 1], found {config.options.failure_fraction}"
        )
    jobs = plan_jobs(
        list(config.tasks),
        list(config.robots),
        episodes=config.episodes,
        sessions=config.sessions,
        seed=config.seed,
    )  # checks the counts and the seed before anything is written
    from xembody.envs.reach import refuse_unreachable

    refuse_unreachable(config.robots, config.tasks)  # a task the arm cannot reach: refused here
    out = Path(config.out)
    for parent in (out, *out.parents):
        if parent.exists():
            if not parent.is_dir():
                raise ConfigError(f"--raw: {parent} exists and is not a directory")
            break
    out.mkdir(parents=True, exist_ok=True)
    manifest = Manifest.load(out)
    by_session: dict[str, list[EpisodeJob]] = {}
    for job in jobs:
        by_session.setdefault(job.session_key, []).append(job)
    done_sessions = {key for key, group in by_session.items() if _session_complete(out, key, group)}
    todo = [
        j
        for j in jobs
        if j.session_key not in done_sessions
        and not (j.key in manifest and part_path(out, j).exists())
    ]
    skipped = len(jobs) - len(todo)
    start = time.perf_counter()
    steps = 0
    bar = progress_bar(len(jobs), "collect", "ep", enabled=progress, initial=skipped)
    remaining = {k: {j.key for j in g if j in todo} for k, g in by_session.items()}

    def finished(result: JobResult) -> None:
        nonlocal steps
        job = result.job
        manifest.add(
            EpisodeRecord(job.key, job.seed, result.steps, result.success, round(result.seconds, 3))
        )
        steps += result.steps
        remaining[job.session_key].discard(job.key)
        if not remaining[job.session_key]:
            _merge_session(
                out, job.session_key, [j.episode_id for j in by_session[job.session_key]]
            )
        bar.update(1)
        bar.set_postfix(steps=steps, refresh=False)

    # Sessions whose episodes are all finished but were never merged (a run killed mid-merge).
    for key, group in by_session.items():
        if key not in done_sessions and not remaining[key]:
            _merge_session(out, key, [j.episode_id for j in group])
    _run_jobs(todo, str(out), config.options, config.workers, finished)
    bar.close()
    files = tuple(str(_session_file(out, k)) for k in by_session)
    successes: dict[str, tuple[int, int]] = {}
    for job in jobs:
        rec = manifest.records.get(job.key)
        if rec is None:
            continue
        key = f"{job.robot}/{job.task}"
        s, n = successes.get(key, (0, 0))
        successes[key] = (s + int(rec.success), n + 1)
    return CollectSummary(len(todo), skipped, successes, files, time.perf_counter() - start, steps)


def _session_file(out: Path, key: str) -> Path:
    robot, task, name = key.split("/")
    return recording_path(out, robot, task, int(name.split("_")[1]))


def _session_complete(out: Path, key: str, group: list[EpisodeJob]) -> bool:
    path = _session_file(out, key)
    if not path.exists():
        return False
    try:
        header = read_header(path)
    except RecordingError:
        return False
    return {j.episode_id for j in group} <= set(header.episode_ids)


def _run_jobs(
    jobs: list[EpisodeJob],
    out: str,
    options: WorkerOptions,
    workers: int,
    on_result: Callable[[JobResult], None],
) -> None:
    if not jobs:
        return
    if workers == 1:
        for job in jobs:
            on_result(record_episode(job, out, options))
        return
    from concurrent.futures import FIRST_COMPLETED, Future, wait

    from xembody._threads import worker_pool

    # each worker: its own simulator and GL context, and its share of the cores
    with worker_pool(workers, initializer=_quiet_worker) as pool:
        pending: set[Future[JobResult]] = set()
        queue = list(jobs)
        while queue or pending:
            while queue and len(pending) < 2 * workers:
                pending.add(pool.submit(record_episode, queue.pop(0), out, options))
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                on_result(fut.result())


def _quiet_worker() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")


__all__ = ["CollectConfig", "CollectSummary", "collect"]
