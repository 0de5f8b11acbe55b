"""The ``fetch`` embodiment: registry entry, exported URDF and the check against gymnasium-robotics."""

from __future__ import annotations

import numpy as np
import pytest

from xembody.cli import main
from xembody.robots import get_robot
from xembody.sim.check import POS_TOL_MM, ROT_TOL_DEG, check_robot
from xembody.sim.fetch_reference import (
    ARM_JOINTS,
    PREFIX,
    TORSO_JOINT,
    TORSO_QPOS,
    FetchSimReference,
    build_fetch_env,
    fetch_sim_reference,
)


@pytest.fixture(scope="module")
def sim() -> FetchSimReference:
    return fetch_sim_reference("FetchPickAndPlace")


def test_registry_entry() -> None:
    c = get_robot("fetch")
    assert c.simulator is not None and c.simulator.backend == "gymnasium_robotics"
    assert c.simulator.robot == "FetchPickAndPlace"
    assert c.action_mask == (True, True, True, False, False, False, True)
    assert c.control_hz == 20.0 and c.dof == 7 and c.urdf_path.is_file()
    assert c.joint_names == tuple(j.removeprefix(PREFIX) for j in ARM_JOINTS)
    assert not c.has_wrist_camera


def test_entry_matches_the_simulator(sim: FetchSimReference) -> None:
    c = get_robot("fetch")
    for (lo, hi), r in zip(c.joint_limits, sim.joint_ranges(), strict=True):
        assert (lo, hi) == (r if r is not None else (-2 * np.pi, 2 * np.pi))
    g = sim.measure_gripper_range()
    assert g.qpos_open == pytest.approx(c.gripper.qpos_open, abs=1e-5)
    assert g.qpos_closed == pytest.approx(c.gripper.qpos_closed, abs=1e-5)
    assert c.gripper.width_range == pytest.approx((g.width_closed, g.width_open), abs=1e-5)
    assert 0.1 < g.width_open < 0.103  # two fingers of 0.05 m stroke + 1.8 mm gap


def test_shipped_urdf_is_the_export(sim: FetchSimReference) -> None:
    """The committed URDF is what tools/export_fetch_urdf.py writes from the compiled model."""
    from xembody.sim.mjcf_export import export_serial_urdf

    exported = export_serial_urdf(
        sim.model, PREFIX + "torso_lift_link", PREFIX + "gripper_link", robot_name="fetch",
        strip_prefix=PREFIX,
    )  # fmt: skip
    shipped = get_robot("fetch").urdf_path.read_text(encoding="utf-8")
    body = shipped[shipped.index("<robot") :]
    assert exported.urdf[exported.urdf.index("<robot") :] == body


def test_check_passes(sim: FetchSimReference) -> None:
    result = check_robot(get_robot("fetch"), samples=60, seed=1)
    assert result.passed, result.failures
    assert result.pos_err_max_mm < POS_TOL_MM / 100 and result.rot_err_max_deg < ROT_TOL_DEG / 100
    assert result.simulator == "FetchPickAndPlace+FetchGripper"
    # gymnasium-robotics' start pose is gripper-down, fingers closing along canonical y
    assert result.home_angle_from_down_deg < 0.2
    assert result.approach_err_max_deg < 0.01 and result.closing_err_max_deg < 0.01


def test_torso_stays_at_its_limit() -> None:
    """Why the torso starts at its lower limit: from gymnasium-robotics' 0 it creeps upward."""
    env = build_fetch_env("FetchPickAndPlace")
    env.reset(seed=0)
    adr = env.model.jnt_qposadr[env.model.joint(TORSO_JOINT).id]
    for k in range(40):
        env.step(np.array([0.3 if k < 20 else -0.3, 0.0, 0.0, 1.0], dtype=np.float32))
    assert abs(env.data.qpos[adr] - TORSO_QPOS) < 1e-4
    assert 1.0 / env.dt == pytest.approx(20.0)
    env.close()


def test_cli_check(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["robots", "check", "fetch", "--samples", "10"]) == 0
    out = capsys.readouterr().out
    assert "fetch" in out and "PASS" in out and "FetchPickAndPlace+FetchGripper" in out


def test_unknown_scene() -> None:
    from xembody.errors import EnvError

    with pytest.raises(EnvError, match=r"expected a Fetch scene.*found 'FetchPickPlace'.*did you"):
        build_fetch_env("FetchPickPlace")


def test_base_transform_is_the_torso_in_the_canonical_frame(sim: FetchSimReference) -> None:
    """Canonical origin at the shoulder-pan mount, base-link axes; the torso link sits below it."""
    c = get_robot("fetch")
    T = sim.body_poses(sim.init_qpos, PREFIX + "torso_lift_link")[0]
    np.testing.assert_allclose(c.T_canonical_urdfbase.matrix, T, atol=1e-9)
    mount = sim.body_poses(sim.init_qpos * 0.0, PREFIX + "shoulder_pan_link")[0]
    np.testing.assert_allclose(mount[:3, 3], 0.0, atol=1e-9)
    bf = sim.base_frame_check
    assert bf.table_found and bf.table_direction[0] > 0.999 and bf.base_z_angle_deg == 0.0
