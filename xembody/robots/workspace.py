"""An arm's workspace box (canonical frame, metres): where the environments place and clip targets.

Two estimates, one per source of knowledge:

- :func:`estimate_workspace`: from the reach alone (a URDF registered without a simulator, where
  the table is not known; ``xembody robots register``): fractions of the reach
  (:data:`WORKSPACE_FRACTIONS`), rounded inward;
- :func:`reachable_box`: over a known table, the largest axis-aligned box from the table top up
  ``height`` in which IK (joint limits respected, collisions not checked) reaches every point of a
  grid with the TCP pointing straight down (180 deg about x); the built-in robots' boxes
  (tools/export_builtin_urdfs.py).

Simulator-free: plain kinematics (:class:`~xembody.robots.kinematics.Kinematics`).
"""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING

import numpy as np

from xembody.errors import ConfigError

if TYPE_CHECKING:
    from xembody.robots.kinematics import Kinematics

#: Workspace box as fractions of the reach: (x, y, z) ranges.
WORKSPACE_FRACTIONS: tuple[tuple[float, float], ...] = ((0.2, 0.7), (-0.4, 0.4), (0.0, 0.58))
#: Height of :func:`reachable_box`'s box above the table top, metres.
WORKSPACE_HEIGHT = 0.4
#: Grid points per axis that :func:`reachable_box` searches.
WORKSPACE_GRID = (9, 9, 5)

Box = tuple[tuple[float, float], ...]


def estimate_workspace(reach: float) -> Box:
    """Workspace box from the reach (metres; see :data:`WORKSPACE_FRACTIONS`), rounded inward."""
    if not (math.isfinite(reach) and reach > 0):
        raise ConfigError(f"reach: expected a positive distance, found {reach!r}")
    out = []
    for lo_f, hi_f in WORKSPACE_FRACTIONS:
        lo = math.ceil(round(lo_f * reach * 100, 6)) / 100
        hi = math.floor(round(hi_f * reach * 100, 6)) / 100
        out.append((lo, max(lo, hi)))
    return tuple(out)


def reachable_box(
    kinematics: Kinematics,
    table_x: tuple[float, float],
    table_y: tuple[float, float],
    table_top: float,
    q_home: np.ndarray,
    *,
    seed: int = 0,
    height: float = WORKSPACE_HEIGHT,
    grid: tuple[int, int, int] = WORKSPACE_GRID,
) -> tuple[Box, float]:
    """The largest all-reachable grid box above the table (see the module docstring), rounded to
    0.1 mm, and the fraction of grid points reached. IK starts from ``q_home`` and then from 5
    random configurations (``seed``)."""
    rng = np.random.default_rng(seed)
    (x0, x1), (y0, y1), z0 = table_x, table_y, table_top
    nx, ny, nz = grid
    xs, ys = np.linspace(x0, x1, nx), np.linspace(y0, y1, ny)
    zs = np.linspace(z0, z0 + height, nz)
    pts = np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), axis=-1).reshape(-1, 3)
    T = np.tile(np.diag([1.0, -1.0, -1.0, 1.0]), (len(pts), 1, 1))  # 180 deg about x
    T[:, :3, 3] = pts
    reach = np.zeros(len(pts), dtype=bool)
    seeds = [q_home] + [rng.uniform(kinematics.lower, kinematics.upper) for _ in range(5)]
    for start in seeds:
        todo = np.flatnonzero(~reach)
        if todo.size == 0:
            break
        res = kinematics.ik(T[todo], start, max_iters=200, tol_pos=1e-4, tol_rot=1e-3)
        reach[todo[res.converged]] = True
    ok = reach.reshape(nx, ny, nz)
    column = ok.all(axis=2)  # (nx, ny): reachable from the table top up to `height`
    best, best_box = -1.0, None
    for i0, i1 in itertools.combinations_with_replacement(range(nx), 2):
        for j0, j1 in itertools.combinations_with_replacement(range(ny), 2):
            area = (xs[i1] - xs[i0]) * (ys[j1] - ys[j0])
            if area > best and column[i0 : i1 + 1, j0 : j1 + 1].all():
                best, best_box = area, (i0, i1, j0, j1)
    if best_box is None or best <= 0:
        raise ConfigError(
            f"workspace: no reachable box above the table ({int(reach.sum())} grid points)"
        )
    i0, i1, j0, j1 = best_box
    box = ((xs[i0], xs[i1]), (ys[j0], ys[j1]), (zs[0], zs[-1]))
    return tuple((round(float(a), 4), round(float(b), 4)) for a, b in box), float(reach.mean())


__all__ = [
    "WORKSPACE_FRACTIONS",
    "WORKSPACE_GRID",
    "WORKSPACE_HEIGHT",
    "estimate_workspace",
    "reachable_box",
]
