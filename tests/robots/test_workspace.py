"""The workspace box over a known table (xembody.robots.workspace.reachable_box)."""

from __future__ import annotations

import numpy as np
import pytest

from xembody.errors import ConfigError
from xembody.robots import load_registry
from xembody.robots.kinematics import Kinematics
from xembody.robots.workspace import WORKSPACE_HEIGHT, reachable_box


def test_the_box_lies_on_the_table_and_its_corners_are_reached() -> None:
    kin = Kinematics(load_registry()["panda"])
    q0 = np.clip(np.zeros(kin.dof), kin.lower, kin.upper)
    (bx, by, bz), fraction = reachable_box(kin, (-0.4, 0.4), (-0.4, 0.4), 0.0, q0)
    assert -0.4 <= bx[0] < bx[1] <= 0.4 and -0.4 <= by[0] < by[1] <= 0.4
    assert bz == (0.0, WORKSPACE_HEIGHT) and 0.0 < fraction <= 1.0
    corners = np.array([(x, y, z) for x in bx for y in by for z in bz])
    T = np.tile(np.diag([1.0, -1.0, -1.0, 1.0]), (len(corners), 1, 1))  # TCP pointing down
    T[:, :3, 3] = corners
    reached = np.zeros(len(corners), dtype=bool)
    for start in [q0, *np.random.default_rng(0).uniform(kin.lower, kin.upper, (5, kin.dof))]:
        reached |= kin.ik(T, start, max_iters=200, tol_pos=1e-4, tol_rot=1e-3).converged
    assert reached.all(), corners[~reached]


def test_a_table_out_of_reach_is_one_clear_error() -> None:
    kin = Kinematics(load_registry()["panda"])
    with pytest.raises(ConfigError, match="workspace: no reachable box above the table"):
        reachable_box(kin, (5.0, 6.0), (5.0, 6.0), 0.0, np.zeros(kin.dof))
