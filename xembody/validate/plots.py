"""PNG plots of a validated config: per-dimension histograms overlaid per robot, TCP paths.

Files: ``actions.png`` (the 7 stored action dimensions), ``states.png`` (the 8 state dimensions),
``tcp_trajectories.png`` (x-y and x-z projections of a few episodes per robot, canonical frame,
grasp points marked). Matplotlib's ``Agg`` backend; nothing is shown on screen.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from xembody._atomic import atomic_save_figure
from xembody.validate.context import ACTION_DIMS, STATE_DIMS, Context

TRAJECTORIES_PER_ROBOT = 4
_UNITS_ACTION = ("scaled", "scaled", "scaled", "scaled", "scaled", "scaled", "opening (1 = open)")
_UNITS_STATE = ("m", "m", "m", "", "", "", "", "m")


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _histograms(
    ctx: Context, key: str, dims: tuple[str, ...], units: tuple[str, ...], path: Path, title: str
) -> Path:
    plt = _pyplot()
    from matplotlib.ticker import MaxNLocator

    cols = 4
    rows = int(np.ceil(len(dims) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    data = {}
    for name, episodes in ctx.episodes.items():
        arrays = [getattr(ep, key) for ep in episodes if getattr(ep, key) is not None]
        if arrays:
            a = np.concatenate(arrays).astype(np.float64)
            data[name] = a
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for d, dim in enumerate(dims):
        ax = axes[d // cols][d % cols]
        values = [v[:, d][np.isfinite(v[:, d])] for v in data.values()]
        finite = np.concatenate(values) if values else np.zeros(0)
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        if hi - lo < 1e-9:
            lo, hi = lo - 0.5, hi + 0.5
        bins = np.linspace(lo, hi, 41)
        for i, (name, v) in enumerate(data.items()):
            x = v[:, d][np.isfinite(v[:, d])]
            color = colors[i % len(colors)]
            # a translucent fill with the legend entry, and a solid outline over it
            for style in (
                {"histtype": "stepfilled", "alpha": 0.35, "label": f"{name} (n={x.size})"},
                {"histtype": "step", "linewidth": 1.2},
            ):
                ax.hist(x, bins=bins, density=True, color=color, **style)
        ax.set_title(dim)
        ax.set_xlabel(units[d])
        ax.set_yticks([])
        ax.xaxis.set_major_locator(MaxNLocator(nbins=5))
    for d in range(len(dims), rows * cols):
        axes[d // cols][d % cols].axis("off")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.suptitle(title, fontsize=13, y=0.99)
    fig.legend(handles, labels, loc="upper center", ncol=max(1, len(labels)), fontsize=10,
               frameon=False, bbox_to_anchor=(0.5, 0.95))  # fmt: skip
    fig.tight_layout(rect=(0, 0, 1, 0.90))
    atomic_save_figure(fig, path, dpi=90)
    plt.close(fig)
    return path


def _trajectories(ctx: Context, path: Path) -> Path:
    from xembody.validate.cross import grasp_points

    plt = _pyplot()
    fig, (ax_xy, ax_xz) = plt.subplots(1, 2, figsize=(12, 5.2))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (name, episodes) in enumerate(ctx.episodes.items()):
        color = colors[i % len(colors)]
        chosen = [ep for ep in episodes if ep.state is not None][:TRAJECTORIES_PER_ROBOT]
        for k, ep in enumerate(chosen):
            p = np.asarray(ep.state)[:, :3].astype(np.float64)
            label = name if k == 0 else None
            ax_xy.plot(p[:, 0], p[:, 1], color=color, alpha=0.8, linewidth=1.2, label=label)
            ax_xz.plot(p[:, 0], p[:, 2], color=color, alpha=0.8, linewidth=1.2)
            ax_xy.plot(p[0, 0], p[0, 1], "o", color=color, markersize=4)
            ax_xz.plot(p[0, 0], p[0, 2], "o", color=color, markersize=4)
        grasp = grasp_points(chosen)
        if len(grasp):
            ax_xy.plot(grasp[:, 0], grasp[:, 1], "x", color=color, markersize=8, mew=2)
            ax_xz.plot(grasp[:, 0], grasp[:, 2], "x", color=color, markersize=8, mew=2)
        config = ctx.configs.get(name)
        if config is not None:
            (x0, x1), (y0, y1), (z0, z1) = config.workspace
            ax_xy.add_patch(
                plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls="--", ec=color, alpha=0.5)
            )
            ax_xz.add_patch(
                plt.Rectangle((x0, z0), x1 - x0, z1 - z0, fill=False, ls="--", ec=color, alpha=0.5)
            )
    ax_xy.set(xlabel="x (m, forward)", ylabel="y (m, left)", title="TCP top view (x-y)")
    ax_xz.set(xlabel="x (m, forward)", ylabel="z (m, up)", title="TCP side view (x-z)")
    for ax in (ax_xy, ax_xz):
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    ax_xy.legend(loc="best", fontsize=9)
    fig.suptitle(
        f"{ctx.data.name}: TCP paths in the canonical base frame (o start, x grasp, "
        "dashed: declared workspace)",
        fontsize=11,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    atomic_save_figure(fig, path, dpi=90)
    plt.close(fig)
    return path


def write_plots(ctx: Context, out_dir: Path) -> list[Path]:
    """Write the three PNGs into ``out_dir`` (created); return their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    name = ctx.data.name
    return [
        _histograms(
            ctx,
            "action",
            ACTION_DIMS,
            _UNITS_ACTION,
            out_dir / "actions.png",
            f"{name}: stored action per dimension, per robot (density)",
        ),
        _histograms(
            ctx,
            "state",
            STATE_DIMS,
            _UNITS_STATE,
            out_dir / "states.png",
            f"{name}: state per dimension, per robot (density)",
        ),
        _trajectories(ctx, out_dir / "tcp_trajectories.png"),
    ]


__all__ = ["TRAJECTORIES_PER_ROBOT", "write_plots"]
