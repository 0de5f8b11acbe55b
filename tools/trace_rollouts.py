"""Trace closed-loop rollouts of a diagnostic policy around the grasp (not part of `make test`).

Trains one policy with the diagnostic's functions (``--train single`` on ``xdemo/<robot>``, or
``pooled`` on every robot of ``xdemo/all``), rolls it out on ``--robot`` and writes every step (TCP,
object, width, action) to ``--out``. It prints, for successes and failures, the TCP-object offset
at the first close command, how many steps later the policy first commands "up" (dz > 0.1) and
the finger width then, whether it re-opened, the deepest TCP dive below the close height, and
how far the TCP rose over the object and the object itself while the fingers stayed closed:
the measurements behind README "What it found" (the ur5e dive, the panda early lift). Example::

    python tools/trace_rollouts.py --data-dir tfds --robot ur5e --train pooled --rollouts 30
"""

from __future__ import annotations

import argparse
import json
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np


def _trace(args: tuple[dict, Any, str, str, list[int]]) -> list[dict[str, Any]]:
    import torch

    from xembody.diagnose.evaluate import make_eval_env, policy_fn, rollout_seed, trace_rollout
    from xembody.diagnose.models import make_policy

    torch.set_num_threads(1)
    weights, spec, task, robot, indices = args
    model = make_policy(spec)
    model.load_state_dict(weights)
    model.eval()
    act = policy_fn(model)
    env = make_eval_env(task, robot)
    traces = []
    try:
        for i in indices:
            t = trace_rollout(env, act, rollout_seed(0, i))
            traces.append(
                {
                    "rollout": i,
                    "tcp": t.tcp.tolist(),
                    "object": t.obj.tolist(),
                    "width": t.width.tolist(),
                    "action": t.actions.tolist(),
                    "success": t.success,
                }
            )
    finally:
        env.close()
    return traces


def grasp_summary(tr: dict[str, Any]) -> dict[str, Any] | None:
    """What one traced rollout did around its first close command (None: it never closed)."""
    a, tcp, obj = (np.asarray(tr[k]) for k in ("action", "tcp", "object"))
    width = 1000.0 * np.asarray(tr["width"])
    closed = np.flatnonzero(a[:, 6] < 0.5)
    if not len(closed):
        return None
    t0 = int(closed[0])
    up = np.flatnonzero(a[t0:, 2] > 0.1)
    lift = t0 + int(up[0]) if len(up) else None
    opened = np.flatnonzero(a[t0:, 6] >= 0.5)
    held = slice(t0, t0 + int(opened[0]) + 1 if len(opened) else None)
    over = tcp[held, 2] - obj[held, 2]  # the TCP's height over the cube while closed
    return {
        "offset_mm": (1000.0 * (obj[t0] - tcp[t0])).round(1).tolist(),
        "lift_after": None if lift is None else lift - t0,
        "width_at_lift_mm": None if lift is None else round(float(width[lift]), 1),
        "reopened": bool(len(opened)),
        "dive_mm": round(float(1000.0 * (tcp[t0, 2] - tcp[t0:, 2].min())), 1),
        # how far the fingers slid up the object, and how far it rose, until they re-opened
        "slide_mm": round(float(1000.0 * (over.max() - over[0])), 1),
        "object_rise_mm": round(float(1000.0 * (obj[held, 2].max() - obj[t0, 2])), 1),
    }


def main() -> int:
    from xembody.cli.diagnose import add_history_args  # the experiment's defaults

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", required=True)
    parser.add_argument("--robot", required=True)
    parser.add_argument(
        "--robots", default="panda,ur5e,kinova3", help="pooled: the training robots"
    )
    parser.add_argument("--train", choices=("single", "pooled"), default="pooled")
    parser.add_argument("--task", default="Lift")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rollouts", type=int, default=30)
    parser.add_argument("--steps", type=int, default=10_000)
    add_history_args(parser)
    parser.add_argument("--out", type=Path, default=Path("traces.json"))
    args = parser.parse_args()

    from xembody._atomic import atomic_write_text
    from xembody.diagnose.data import load_episodes, transitions_from_episodes
    from xembody.diagnose.models import PolicySpec
    from xembody.diagnose.train import TrainConfig, train_bc

    kw: dict[str, Any] = {"data_dir": args.data_dir, "successful_only": True}
    if args.train == "single":
        episodes = load_episodes(f"xdemo/{args.robot}", "train", **kw)
    else:
        episodes = [
            e
            for r in args.robots.split(",")
            for e in load_episodes("xdemo/all", "train", embodiments=[r], **kw)
        ]
    data = transitions_from_episodes(
        episodes, history=args.history, history_inputs=args.history_inputs
    )
    spec = PolicySpec(
        obs_dim=data.obs.shape[1], history=args.history, history_inputs=args.history_inputs
    )
    model = train_bc(data, spec, TrainConfig(steps=args.steps, seed=args.seed, obs_noise=0.02))
    weights = {k: v.clone() for k, v in model.state_dict().items()}
    halves = [list(range(k, args.rollouts, 2)) for k in (0, 1)]
    with Pool(2) as pool:
        parts = pool.map(_trace, [(weights, spec, args.task, args.robot, h) for h in halves])
    traces = sorted((t for p in parts for t in p), key=lambda t: t["rollout"])
    atomic_write_text(args.out, json.dumps(traces) + "\n")
    wins = sum(t["success"] for t in traces)
    print(
        f"{args.train} policy on {args.robot}: {wins}/{len(traces)} successful; traces in {args.out}"
    )
    for ok in (True, False):
        rows = [s for t in traces if t["success"] == ok and (s := grasp_summary(t)) is not None]
        if not rows:
            continue
        lift = [r["lift_after"] for r in rows if r["lift_after"] is not None]
        width = [r["width_at_lift_mm"] for r in rows if r["width_at_lift_mm"] is not None]
        print(
            f"  {'successes' if ok else 'failures '} ({len(rows)} closed): "
            f"first 'up' {np.median(lift) if lift else '-'} steps after closing "
            f"(range {min(lift) if lift else '-'}-{max(lift) if lift else '-'}), width then "
            f"{np.median(width) if width else '-'} mm; re-opened {sum(r['reopened'] for r in rows)}; "
            f"dive below the close height: median {np.median([r['dive_mm'] for r in rows]):.1f} mm, "
            f"max {max(r['dive_mm'] for r in rows):.1f} mm; while closed, the TCP rose over the "
            f"object by median {np.median([r['slide_mm'] for r in rows]):.1f} mm and the object "
            f"by {np.median([r['object_rise_mm'] for r in rows]):.1f} mm"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
