"""The seven built-in robosuite arms: registry entries, shipped URDFs, and the kinematics check."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from xembody.cli import main
from xembody.errors import ConfigError
from xembody.robots import get_robot, load_registry
from xembody.robots.transforms import Transform
from xembody.sim.check import POS_TOL_MM, ROT_TOL_DEG, CheckReport, check_robot, check_robots
from xembody.sim.reference import (
    BASE_BODY,
    GRIPPER_PREFIX,
    ROBOSUITE_ROBOTS,
    ROBOT_PREFIX,
    sim_reference,
    tcp_axes_from_geometry,
)

BUILTINS = tuple(ROBOSUITE_ROBOTS)
SAMPLES = 50


@pytest.fixture(scope="module")
def report() -> CheckReport:
    reg = load_registry(builtins=True)
    return check_robots([reg[n] for n in BUILTINS], samples=SAMPLES, seed=0)


def test_registry_has_the_seven_builtins() -> None:
    reg = load_registry()
    assert set(BUILTINS) <= set(reg)
    for name in BUILTINS:
        c = reg[name]
        assert c.simulator is not None and c.simulator.backend == "robosuite"
        assert c.simulator.robot == ROBOSUITE_ROBOTS[name]
        assert c.urdf_path.is_file()
        assert c.control_hz == 20.0 and c.action_mask == (True,) * 7
        lo, hi = c.gripper.width_range
        assert 0.0 <= lo < hi < 0.2
        (x0, x1), (y0, y1), (z0, z1) = c.workspace
        assert 0.0 < x0 < x1 and y0 < 0.0 < y1 and z0 < z1


@pytest.mark.parametrize("name", BUILTINS)
def test_entry_matches_the_simulator(name: str) -> None:
    """Joint names, limits and gripper joints are the sim's (minus prefixes), URDFs up to date."""
    c = get_robot(name)
    sim = sim_reference(c.simulator.robot, c.simulator.gripper)  # type: ignore[union-attr]
    assert c.simulator.gripper == sim.gripper  # type: ignore[union-attr]
    assert len(c.joint_names) == len(sim.arm_joints)
    for (lo, hi), r in zip(c.joint_limits, sim.joint_ranges(), strict=True):
        if r is not None:
            assert (lo, hi) == r
        else:
            assert (lo, hi) == (-2 * np.pi, 2 * np.pi)
    assert c.gripper.joint_names == tuple(
        j.removeprefix(GRIPPER_PREFIX) for j in sim.gripper_joints
    )
    if c.urdf.startswith("package:xembody/"):
        from xembody.sim.mjcf_export import export_serial_urdf

        assert c.joint_names == tuple(j.removeprefix(ROBOT_PREFIX) for j in sim.arm_joints)
        ex = export_serial_urdf(
            sim.model, BASE_BODY, sim.ee_body, robot_name=name, strip_prefix=ROBOT_PREFIX
        )
        shipped = c.urdf_path.read_text()
        body = lambda t: t[t.index("<robot") :]  # noqa: E731  (the header comment names versions)
        # the finger-pad chains (tools/export_gripper_pads.py) sit after their marker
        mark = shipped.find("  <!-- finger-pad chains")
        assert (mark >= 0) == bool(c.gripper.pads)
        arm = shipped[:mark] + "</robot>\n" if mark >= 0 else shipped
        assert body(arm) == body(ex.urdf), (
            f"{c.urdf_path} is stale: run tools/export_builtin_urdfs.py"
        )


def test_every_builtin_passes_the_check(report: CheckReport) -> None:
    assert [r.name for r in report.results] == list(BUILTINS)
    assert report.passed, report.table()
    for r in report.results:
        assert r.samples == SAMPLES
        assert r.pos_err_max_mm <= POS_TOL_MM and r.rot_err_max_deg <= ROT_TOL_DEG
        assert r.pos_err_mean_mm <= r.pos_err_max_mm
        assert r.base_z_angle_deg < 1e-6 and r.table_direction[0] > 0
    table = report.table()
    for name in BUILTINS:
        assert name in table
    assert "FAIL" not in table


def test_tcp_orientation_follows_the_gripper(report: CheckReport) -> None:
    """T_ee_tcp's rotation is the one the finger pads give now (z approach, y closing)."""
    for name in BUILTINS:
        c = get_robot(name)
        sim = sim_reference(c.simulator.robot, c.simulator.gripper)  # type: ignore[union-attr]
        from xembody.robots.kinematics import kinematics_for

        T_home = kinematics_for(c).fk(sim.init_qpos)
        geom = sim.gripper_geometry(sim.init_qpos)
        axes = tcp_axes_from_geometry(geom)
        R_expected = geom.site[0, :3, :3] @ axes.R_site_tcp
        np.testing.assert_allclose(T_home[:3, :3], R_expected, atol=1e-6)
        np.testing.assert_allclose(T_home[:3, 3], geom.site[0, :3, 3], atol=1e-6)
        assert T_home[0, 0] > 0  # the sign convention: TCP x forward at the default pose
    angles = {r.name: r.home_angle_from_down_deg for r in report.results}
    assert all(a < 20.0 for a in angles.values()), angles


@pytest.mark.parametrize(("robot", "samples"), [("panda", 20), ("fetch", 10)])
def test_check_detects_a_wrong_tcp_offset(robot: str, samples: int) -> None:
    """A TCP 1 mm off along its z axis fails the check (robosuite and Fetch references)."""
    c = get_robot(robot)
    shifted = Transform.from_matrix(c.T_ee_tcp.matrix @ Transform((0.0, 0.0, 0.001)).matrix)
    result = check_robot(dataclasses.replace(c, T_ee_tcp=shifted), samples=samples)
    assert not result.passed
    assert result.pos_err_max_mm == pytest.approx(1.0, abs=1e-3)
    assert any("position error" in f for f in result.failures)


def test_check_detects_a_flipped_tcp_rotation() -> None:
    c = get_robot("ur5e")
    flip = Transform((0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0))  # 180 deg about the TCP z axis
    result = check_robot(
        dataclasses.replace(c, T_ee_tcp=Transform.from_matrix(c.T_ee_tcp.matrix @ flip.matrix)),
        samples=10,
    )
    assert not result.passed
    assert result.rot_err_max_deg == pytest.approx(180.0, abs=1e-3)
    # the closing axis is sign-free, so the axes check alone would not see this flip
    assert result.closing_err_max_deg < 10.0


def test_check_needs_a_robosuite_simulator() -> None:
    c = dataclasses.replace(get_robot("panda"), simulator=None)
    with pytest.raises(
        ConfigError,
        match=r"entry 'panda', field 'simulator': the check needs a robosuite simulator spec",
    ):
        check_robot(c)


def test_cli_check(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["robots", "check", "panda", "--samples", "20", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    assert "panda" in out and "PASS" in out and "Panda+PandaGripper" in out
    assert main(["robots", "check"]) == 2
    assert "give one robot NAME or --all" in capsys.readouterr().err
    assert main(["robots", "check", "pandaa"]) == 2
    assert "did you mean 'panda'" in capsys.readouterr().err
    assert main(["robots", "check", "panda", "--samples", "0"]) == 2
    assert "--samples must be >= 1" in capsys.readouterr().err


def test_gripper_range_is_measured() -> None:
    """Re-measure the panda gripper in the sim: the registry numbers are that measurement."""
    c = get_robot("panda")
    sim = sim_reference(c.simulator.robot, c.simulator.gripper)  # type: ignore[union-attr]
    axes = tcp_axes_from_geometry(sim.gripper_geometry(sim.init_qpos))
    g = sim.measure_gripper_range(axes.closing_site)
    assert g.qpos_open == pytest.approx(c.gripper.qpos_open, abs=1e-5)
    assert g.qpos_closed == pytest.approx(c.gripper.qpos_closed, abs=1e-5)
    assert g.width_open == pytest.approx(c.gripper.width_range[1], abs=1e-5)
    assert g.width_closed == pytest.approx(c.gripper.width_range[0], abs=1e-5)
