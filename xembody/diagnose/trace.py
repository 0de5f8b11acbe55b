"""Closed-loop rollouts of one diagnostic policy traced around the grasp (``xembody trace``).

:func:`run_trace` trains one policy as the diagnostic trains its policies (``single`` on
``xdemo/<robot>``, or ``pooled`` on every robot of ``xdemo/all``), rolls it out on the robot and
keeps every step (TCP position and orientation, object, finger width, action) and the diagnostic's
outcome of each rollout. :func:`grasp_summary` says what one rollout did around its first close
command: the TCP-object offset then, in the canonical frame and in the TCP's own frame (its y is
the closing axis, the left jaw towards the right one: a one-jaw gripper's fixed jaw is its left),
the yaw of the closing axis off the object's nearest face (a box's: its x or y axis),
how many steps later the policy first commands "up" (dz > 0.1) and the finger width then, whether
it re-opened, the deepest TCP dive below the close height, and how far the TCP rose over the object
and the object itself while the fingers stayed closed. docs/diagnostic.md says when to use it (a
failure phase, then a trace).
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from xembody.diagnose.experiment import DiagnoseConfig
from xembody.diagnose.failures import OUTCOMES, SHORT, classify_rollout
from xembody.normalize.rotations import quat_xyzw_to_matrix

POLICIES = ("single", "pooled")
TRACES_FILE = "traces.json"


@dataclass(frozen=True)
class TraceConfig:
    """What to train and trace (the training defaults are the diagnostic's)."""

    robot: str
    policy: str = "pooled"  # POLICIES
    #: the training robots of a pooled policy
    robots: tuple[str, ...] = ("panda", "ur5e", "kinova3")
    task: str = DiagnoseConfig.task
    steps: int = DiagnoseConfig.steps
    obs_noise: float = DiagnoseConfig.obs_noise
    history: int = DiagnoseConfig.history
    history_inputs: str = DiagnoseConfig.history_inputs
    seed: int = DiagnoseConfig.seed
    eval_rollouts: int = 30
    start: str = DiagnoseConfig.start
    workers: int = 2
    data_dir: str | None = None
    out: str = "out/trace"


@dataclass(frozen=True)
class TraceResult:
    config: TraceConfig
    traces: tuple[dict[str, Any], ...]
    path: Path

    def lines(self) -> list[str]:
        """The successes' and the failures' grasps in one line each."""
        c = self.config
        wins = sum(t["success"] for t in self.traces)
        out = [
            f"{c.policy} policy on {c.robot}: {wins}/{len(self.traces)} successful; traces in "
            f"{self.path}"
        ]
        outcomes = Counter(str(t["outcome"]) for t in self.traces if "outcome" in t)
        if outcomes:
            out.append("  outcomes: " + ", ".join(
                f"{SHORT[o]} {outcomes[o]}" for o in OUTCOMES if outcomes[o]))  # fmt: skip
        for ok in (True, False):
            rows = [s for t in self.traces if t["success"] == ok and (s := grasp_summary(t))]
            if rows:
                out.append(f"  {'successes' if ok else 'failures '} ({len(rows)} closed): "
                           + _describe(rows))  # fmt: skip
        return out


def _describe(rows: list[dict[str, Any]]) -> str:
    lift = [r["lift_after"] for r in rows if r["lift_after"] is not None]
    width = [r["width_at_lift_mm"] for r in rows if r["width_at_lift_mm"] is not None]
    aim = [r["aim_mm"][1] for r in rows if "aim_mm" in r]
    aimed = (
        f"TCP off the object along the closing axis (TCP y) median {np.median(aim):+.1f} mm "
        f"(range {min(aim):+.1f} to {max(aim):+.1f}); "
        if aim
        else ""
    )
    yaw = [abs(r["yaw_deg"]) for r in rows if "yaw_deg" in r]
    if yaw:
        aimed += f"closing axis off the object's face by median {np.median(yaw):.1f} deg "
        aimed += f"(max {max(yaw):.1f}); "
    return (
        aimed + f"first 'up' {np.median(lift) if lift else '-'} steps after closing "
        f"(range {min(lift) if lift else '-'}-{max(lift) if lift else '-'}), width then "
        f"{np.median(width) if width else '-'} mm; re-opened {sum(r['reopened'] for r in rows)}; "
        f"dive below the close height: median {np.median([r['dive_mm'] for r in rows]):.1f} mm, "
        f"max {max(r['dive_mm'] for r in rows):.1f} mm; while closed, the TCP rose over the "
        f"object by median {np.median([r['slide_mm'] for r in rows]):.1f} mm and the object "
        f"by {np.median([r['object_rise_mm'] for r in rows]):.1f} mm"
    )


def grasp_summary(trace: dict[str, Any]) -> dict[str, Any] | None:
    """What one traced rollout did around its first close command (None: it never closed)."""
    a, tcp, obj = (np.asarray(trace[k]) for k in ("action", "tcp", "object"))
    width = 1000.0 * np.asarray(trace["width"])
    closed = np.flatnonzero(a[:, 6] < 0.5)
    if not len(closed):
        return None
    t0 = int(closed[0])
    up = np.flatnonzero(a[t0:, 2] > 0.1)
    lift = t0 + int(up[0]) if len(up) else None
    opened = np.flatnonzero(a[t0:, 6] >= 0.5)
    held = slice(t0, t0 + int(opened[0]) + 1 if len(opened) else None)
    over = tcp[held, 2] - obj[held, 2]  # the TCP's height over the object while closed
    summary: dict[str, Any] = {
        "offset_mm": (1000.0 * (obj[t0] - tcp[t0])).round(1).tolist(),
        "lift_after": None if lift is None else lift - t0,
        "width_at_lift_mm": None if lift is None else round(float(width[lift]), 1),
        "reopened": bool(len(opened)),
        "dive_mm": round(float(1000.0 * (tcp[t0, 2] - tcp[t0:, 2].min())), 1),
        # how far the fingers slid up the object, and how far it rose, until they re-opened
        "slide_mm": round(float(1000.0 * (over.max() - over[0])), 1),
        "object_rise_mm": round(float(1000.0 * (obj[held, 2].max() - obj[t0, 2])), 1),
    }
    if "quat" in trace:
        # the TCP's position relative to the object, in the TCP's frame (the sign of
        # ``xembody robots expert --aim-offset``: y > 0 is towards the right jaw)
        R = quat_xyzw_to_matrix(np.asarray(trace["quat"][t0], dtype=np.float64))
        summary["aim_mm"] = (1000.0 * (R.T @ (tcp[t0] - obj[t0]))).round(1).tolist()
        if "object_quat" in trace:
            R_obj = quat_xyzw_to_matrix(np.asarray(trace["object_quat"][t0], dtype=np.float64))
            yaw = math.degrees(math.atan2(R[1, 1], R[0, 1]) - math.atan2(R_obj[1, 0], R_obj[0, 0]))
            summary["yaw_deg"] = round((yaw + 45.0) % 90.0 - 45.0, 1)
    return summary


def _trace_job(job: tuple[dict[str, Any], Any, TraceConfig, list[int]]) -> list[dict[str, Any]]:
    """Rollouts ``indices`` of the policy with ``weights`` (in a worker or in this process)."""
    import torch

    from xembody.diagnose.evaluate import make_eval_env, policy_fn, rollout_seed, trace_rollout
    from xembody.diagnose.models import make_policy

    torch.set_num_threads(1)
    weights, spec, config, indices = job
    model = make_policy(spec)
    model.load_state_dict(weights)
    model.eval()
    act = policy_fn(model)
    env = make_eval_env(config.task, config.robot, start=config.start)
    traces = []
    try:
        for i in indices:
            t = trace_rollout(env, act, rollout_seed(config.seed, i))
            phases = classify_rollout(t.tcp, t.obj, t.actions, t.success, width=t.width)
            traces.append({"rollout": i, "tcp": t.tcp.tolist(), "quat": t.quat.tolist(),
                           "object": t.obj.tolist(), "object_quat": t.obj_quat.tolist(),
                           "width": t.width.tolist(),
                           "action": t.actions.tolist(), "success": t.success,
                           "outcome": phases.outcome})  # fmt: skip
    finally:
        env.close()
    return traces


def _rollouts(jobs: list[Any], workers: int) -> Iterator[list[dict[str, Any]]]:
    """Each job's traces as it finishes (:func:`~xembody._threads.worker_pool`)."""
    if workers <= 1:
        yield from map(_trace_job, jobs)
        return
    from concurrent.futures import as_completed

    from xembody._threads import worker_pool

    with worker_pool(workers) as pool:
        for future in as_completed([pool.submit(_trace_job, job) for job in jobs]):
            yield future.result()


def run_trace(config: TraceConfig, *, progress: bool = False) -> TraceResult:
    """Train the policy, trace ``eval_rollouts`` rollouts, write them to ``<out>/traces.json``."""
    from xembody._atomic import atomic_write_text
    from xembody._progress import progress_bar
    from xembody.diagnose.data import load_episodes, transitions_from_episodes
    from xembody.diagnose.models import PolicySpec
    from xembody.diagnose.train import TrainConfig, train_bc
    from xembody.errors import ConfigError

    if config.policy not in POLICIES:
        raise ConfigError(
            f"--policy: expected one of {', '.join(POLICIES)}, found {config.policy!r}"
        )
    kw: dict[str, Any] = {"data_dir": config.data_dir, "successful_only": True}
    if config.policy == "single":
        episodes = load_episodes(f"xdemo/{config.robot}", "train", **kw)
    else:
        episodes = [e for r in config.robots
                    for e in load_episodes("xdemo/all", "train", embodiments=[r], **kw)]  # fmt: skip
    data = transitions_from_episodes(
        episodes, history=config.history, history_inputs=config.history_inputs
    )
    spec = PolicySpec(
        obs_dim=data.obs.shape[1], history=config.history, history_inputs=config.history_inputs
    )
    train = TrainConfig(steps=config.steps, seed=config.seed, obs_noise=config.obs_noise)
    model = train_bc(data, spec, train, progress=f"train {config.policy}" if progress else None)
    weights = {k: v.clone() for k, v in model.state_dict().items()}
    size = max(1, math.ceil(config.eval_rollouts / (4 * max(1, config.workers))))
    chunks = [list(range(k, min(k + size, config.eval_rollouts)))
              for k in range(0, config.eval_rollouts, size)]  # fmt: skip
    bar = progress_bar(config.eval_rollouts, f"trace {config.robot}", "rollout", enabled=progress)
    traces: list[dict[str, Any]] = []
    for part in _rollouts([(weights, spec, config, c) for c in chunks], config.workers):
        traces.extend(part)
        bar.update(len(part))
    bar.close()
    traces.sort(key=lambda t: int(t["rollout"]))
    path = Path(config.out) / TRACES_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(traces) + "\n")
    return TraceResult(config, tuple(traces), path)


__all__ = ["POLICIES", "TRACES_FILE", "TraceConfig", "TraceResult", "grasp_summary", "run_trace"]
