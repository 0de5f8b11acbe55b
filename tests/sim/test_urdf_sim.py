"""A registered URDF becomes a simulated robot (backend ``mujoco_urdf``): register -> check -> env
episode -> collect -> build, in a temporary registry; bad input is one line with nothing written."""

from __future__ import annotations

import re
import subprocess
import sys
import sysconfig
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from xembody.errors import ConfigError, EnvError, URDFError, XEmbodyError
from xembody.robots.register import Registration
from xembody.robots.registry import REGISTRY_ENV
from xembody.robots.transforms import Transform
from xembody.sim.register import register_simulated_robot

ERD = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
PANDA = ERD / "panda_description/urdf/panda.urdf"
UR3 = ERD / "ur_description/urdf/ur3_robot.urdf"
Z1 = ERD / "z1_description/urdf/z1.urdf"
SO101 = ERD / "so_arm_description/urdf/so101.urdf"
SO101_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll")

pytestmark = pytest.mark.skipif(not UR3.is_file(), reason="example-robot-data not installed")


@pytest.fixture
def user_registry(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    path = tmp_path / "registry.json"
    monkeypatch.setenv(REGISTRY_ENV, str(path))  # inherited by collect's spawned workers
    monkeypatch.setenv("MUJOCO_GL", "egl")
    return path


def _register(name: str, urdf: Path, ee_link: str, **kw: Any) -> Registration:
    kw.setdefault("gripper_width", (0.0, 0.08))
    return register_simulated_robot(name, urdf=urdf, ee_link=ee_link, **kw)


def test_register_env_collect_build(user_registry: Path, tmp_path: Path) -> None:
    """Panda's URDF (example-robot-data, cut at panda_link8) with robosuite's PandaGripper attached:
    the check passes at registration, an expert Lift episode succeeds through ``make`` and the
    Gymnasium id, 2 episodes are collected and ``xdemo/<name>`` builds."""
    import gymnasium

    import xembody.envs as envs
    from xembody.collect.collector import CollectConfig, collect
    from xembody.collect.worker import WorkerOptions

    result = _register("arm_urdf", PANDA, "panda_link8", gripper="parallel")
    cfg = result.config
    assert cfg.simulator is not None
    assert cfg.simulator.backend == "mujoco_urdf" and cfg.simulator.gripper == "PandaGripper"
    assert cfg.gripper.joint_names == ("finger_joint1", "finger_joint2")
    # the grip site of the attached gripper is the TCP: 97 mm out along panda_link8's z axis
    assert np.allclose(cfg.T_ee_tcp.translation, [0.0, 0.0, 0.097], atol=1e-3)

    from xembody.sim.check import check_robot

    assert check_robot(cfg, samples=20).passed

    assert "xembody/Lift-ArmUrdf-v0" in envs.register_all()
    env = gymnasium.make("xembody/Lift-ArmUrdf-v0", obs_mode="lowdim")
    expert = envs.make_expert("Lift", seed=0)
    obs, _ = env.reset(seed=5)
    expert.reset()
    success = False
    for _ in range(200):
        obs, _, success, truncated, info = env.step(expert.act(obs))
        if success or truncated:
            break
    assert success
    assert obs["joint_state"].shape == (7,) and info["gripper_qpos"].shape == (2,)
    env.close()

    raw = tmp_path / "raw"
    options = WorkerOptions(image_size=32, cameras=(), failure_fraction=0.0)
    summary = collect(
        CollectConfig(
            tasks=("Lift",), robots=("arm_urdf",), episodes=2, sessions=1, workers=1,
            out=str(raw), options=options, seed=0,
        ),
        progress=False,
    )  # fmt: skip
    assert summary.recorded == 2
    data = tmp_path / "tfds"
    # a new process, as a user's next command is: xdemo's TFDS configs are made from the registry
    # when xembody.rlds.xdemo is first imported, and another test may have imported it already
    done = subprocess.run(
        [sys.executable, "-m", "xembody", "build", "--raw", str(raw), "--configs", "arm_urdf",
         "--data-dir", str(data), "--no-progress"],
        capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert (data / "xdemo" / "arm_urdf").is_dir()


def _edited(tmp_path: Path, edit: Callable[[str], str]) -> Path:
    """A copy of ur3_robot.urdf, edited, with its mesh paths made absolute."""
    text = UR3.read_text()
    text = text.replace("package://example-robot-data/robots/", f"{ERD}/")
    out = tmp_path / "arm.urdf"
    out.write_text(edit(text))
    return out


def _one_line(exc: XEmbodyError) -> str:
    msg = str(exc)
    assert "\n" not in msg
    return msg


def test_missing_mesh_names_the_link(user_registry: Path, tmp_path: Path) -> None:
    urdf = _edited(tmp_path, lambda t: t.replace("collision/forearm.stl", "collision/gone.stl"))
    with pytest.raises(URDFError) as err:
        _register("arm_a", urdf, "tool0")
    assert re.search(r"arm\.urdf:\d+: link 'forearm_link': mesh file .*gone\.stl.* not found",
                     _one_line(err.value))  # fmt: skip
    assert not user_registry.exists()


def test_missing_inertial_names_the_link(user_registry: Path, tmp_path: Path) -> None:
    def drop(text: str) -> str:
        i = text.index('<link name="wrist_1_link">')
        a = text.index("<inertial>", i)
        b = text.index("</inertial>", a) + len("</inertial>")
        return text[:a] + text[b:]

    with pytest.raises(URDFError) as err:
        _register("arm_b", _edited(tmp_path, drop), "tool0")
    assert "link 'wrist_1_link' moves but has no <inertial> with a positive <mass>" in _one_line(
        err.value
    )
    assert not user_registry.exists()


#: z1's own jaw as README "Simulate your own URDF robot" registers it: the TCP 27 mm from the fixed
#: jaw's face, 15 mm above its tip; opened to 1 rad (57 deg) of its 90; the width measured.
Z1_JAW = dict(
    gripper="urdf", gripper_joints=("jointGripper",), gripper_width=None,
    gripper_qpos=(0.0, -1.0), tcp_offset=Transform((0.185, 0.0, 0.018)),
)  # fmt: skip


def test_own_gripper_drives_the_urdf_jaw(
    user_registry: Path, expert_wins: Callable[..., int]
) -> None:
    """z1 with its own jaw (``--gripper urdf``): the jaw becomes a robosuite gripper model, the
    check passes, the servo spans the registered closed-open range and squeezes with 20 N at the
    TCP, and the common gripper command opens it to 80 mm and closes it."""
    import mujoco

    import xembody.envs as envs
    from xembody.sim.check import check_robot
    from xembody.sim.urdf_mjcf import GRIP_FORCE

    result = _register("jaw_arm", Z1, "link06", **Z1_JAW)
    cfg = result.config
    assert cfg.simulator is not None and cfg.simulator.gripper == "urdf"
    assert cfg.gripper.joint_names == ("jointGripper",)
    assert np.allclose(cfg.T_ee_tcp.translation, [0.185, 0.0, 0.018])
    # measured at the TCP: 0 closed, 63.6 mm at 0.75 rad, where the jaw swings past the TCP
    # line, then along the line through the last 5 measured gaps: 88.5 mm at 1 rad
    g = cfg.gripper
    assert g.width_range == pytest.approx((0.0, 0.0885), abs=1e-3)
    assert len(g.gap_curve) == 21 and g.gap_curve[15] == pytest.approx(0.0636, abs=1e-3)
    assert check_robot(cfg, samples=20).passed
    env = envs.make("Lift", "jaw_arm", obs_mode="lowdim")
    m0 = env.rs_env.sim.model._model
    servo = m0.actuator("gripper0_right_gripper_jointGripper").id
    assert m0.actuator_ctrlrange[servo] == pytest.approx([-1.0, 0.0])
    # hinge 100 mm out along link06's x; TCP at (0.185, 0, 0.018): lever 86.9 mm; + 1 N m friction
    lever = float(np.hypot(0.085, 0.018))
    assert m0.actuator_forcerange[servo] == pytest.approx(
        [-(GRIP_FORCE * lever + 1.0), GRIP_FORCE * lever + 1.0], rel=1e-3
    )
    assert mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_GEOM, "gripper0_right_gripperStator_col0") < 0
    # the wrist as stiff as the built-ins': orientation gain / armature scale (0.375^2), position
    # gain robosuite's
    osc = env.rs_env.robots[0].part_controllers["right"]
    assert np.allclose(osc.kp, [1000.0] * 3 + [200.0 / 0.375**2] * 3)
    obs, _ = env.reset(seed=0)
    assert obs["state"][7] == pytest.approx(0.08, abs=2e-3)  # opening 1: 80 mm
    hold = np.zeros(7, np.float32)
    for _ in range(20):
        obs, *_ = env.step(hold)  # opening 0: closed
    assert obs["state"][7] < 2e-3 and env.gripper_qpos()[0] == pytest.approx(0.0, abs=1e-2)

    env.close()

    # at LiftNear's calibration pose (z1's workspace: at Lift's, joint2 is at its upper limit)
    # z1's motors reach it and hold it with torque to spare
    from xembody.envs.calibration import _move_to, calibrate
    from xembody.envs.experts import down_rotation

    near = envs.make("LiftNear", "jaw_arm", obs_mode="lowdim")
    try:
        near.reset(seed=0)
        pose = np.array(near.task.calibration_position)
        m, d = near.model, near.data
        limits = m.actuator_ctrlrange[:6, 1]
        T = near.fk_T_canonical_tcp()
        _move_to(near, pose, down_rotation(float(np.arctan2(T[1, 1], T[0, 1]))))
        T0 = near.fk_T_canonical_tcp()
        assert np.linalg.norm(T0[:3, 3] - pose) < 5e-3
        peak = 0.0
        for _ in range(30):
            near.step(np.array([0, 0, 0, 0, 0, 0, 1], np.float32))
            peak = max(peak, float(np.max(np.abs(d.ctrl[:6]) / limits)))
        assert np.linalg.norm(near.fk_T_canonical_tcp()[:3, 3] - T0[:3, 3]) < 2e-3
        assert peak < 0.9
        # +28.6 deg of pitch there takes joint4 to its upper limit (after +24 deg): that is the
        # range, not the tracking, so the pitch is measured the other way
        report = calibrate("jaw_arm", axes=("pitch",), hold_steps=5, env=near)
        assert expert_wins(near) >= 9  # the one-jaw kind lifts LiftNear's cube
    finally:
        near.close()
    [row] = report.rows
    assert row.limits == ("+pitch: joint4 upper",) and not row.stopped
    assert row.commanded < 0 and abs(row.error_pct) < 10.0 and report.passed


def test_attached_gripper_overlapping_the_wrist_is_excluded(user_registry: Path) -> None:
    """z1's ``link04`` hull reaches the attached PandaGripper's hand at every joint configuration:
    that contact braked the wrist (roll followed 30 % of the command); excluded, z1 rolls and
    yaws as commanded, and its URDF's 1-2 N m joint friction no longer holds it off its goal."""
    import xembody.envs as envs
    from xembody.envs.calibration import calibrate

    _register("z1_hand", Z1, "link06", gripper="parallel")
    env = envs.make("LiftNear", "z1_hand", obs_mode="lowdim")
    try:
        [overlap] = env.overlaps
        assert (overlap.body1, overlap.body2) == ("robot0_link04", "gripper0_right_right_gripper")
        report = calibrate("z1_hand", axes=("y", "roll", "yaw"), env=env)
    finally:
        env.close()
    assert report.passed, report.failures
    assert all(abs(r.error_pct) < 5.0 for r in report.rows)


def test_a_width_that_is_not_the_measured_gap_is_refused(user_registry: Path) -> None:
    """z1's swinging jaw given as 0-150 mm over 0-1 rad (a guess): the jaws measure
    0-88.5 mm at the TCP over 0-1 rad; refused with the measurement, nothing written."""
    with pytest.raises(ConfigError) as err:
        _register("jaw_guess", Z1, "link06", **{**Z1_JAW, "gripper_width": (0.0, 0.15)})
    msg = _one_line(err.value)
    assert re.search(r"the jaws measure 0\.0-88\.\d mm apart at the TCP from 0 to -1", msg)
    assert "leave --gripper-width out" in msg and "nothing written" in msg
    assert not user_registry.exists()


def test_jaw_gap_of_prismatic_fingers_is_twice_the_finger_travel() -> None:
    """Panda's own fingers (two prismatic joints, 0-40 mm each) at the TCP 103.4 mm out along the
    hand: the measured gap is 0-80 mm, a line within 0.1 mm."""
    from scipy.spatial.transform import Rotation

    from xembody.sim.jaw_gap import measure_jaw_gap
    from xembody.sim.urdf_mjcf import compile_arm

    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", -45, degrees=True).as_matrix()  # the hand's turn on link8
    T[2, 3] = 0.1034
    joints = ("panda_finger_joint1", "panda_finger_joint2")
    arm = compile_arm(
        PANDA, base_link="panda_link0", ee_link="panda_link8",
        joint_names=tuple(f"panda_joint{i}" for i in range(1, 8)), own_gripper=joints,
        T_ee_tcp=T, gripper_qpos=(0.0, 0.04),
    )  # fmt: skip
    gap = measure_jaw_gap(str(arm.gripper_xml), joints, ((0.0, 0.04), (0.0, 0.04)))
    assert gap.width_closed == pytest.approx(0.0, abs=1e-4)
    assert gap.width_open == pytest.approx(0.08, abs=1e-4)
    assert gap.residual < 1e-4 and len(gap.gap) >= 15


def test_armature_scaled_to_the_motors() -> None:
    """robosuite's default armature 5/(i+1) and friction loss 0.1 on Panda-sized motors (80 N m
    and up), scaled by the square of the median URDF effort over 80 N m below that: z1 (30 N m)
    0.14, SO-101 (10 N m) 0.016."""
    import xml.etree.ElementTree as ET

    from xembody.sim.urdf_mjcf import armature_scale, compile_arm

    assert armature_scale((87.0,) * 4 + (12.0,) * 3) == 1.0
    assert armature_scale((30.0, 60.0, 30.0, 30.0, 30.0, 30.0)) == pytest.approx(0.375**2)
    assert armature_scale((10.0,) * 6) == pytest.approx(0.015625)
    joints = tuple(f"joint{i}" for i in range(1, 7))
    arm = compile_arm(Z1, base_link="world", ee_link="link06", joint_names=joints)
    got = {
        j.get("name"): float(j.get("armature", "nan"))
        for j in ET.fromstring(arm.robot_xml).iter("joint")
    }
    assert [got[j] for j in joints] == pytest.approx(
        [0.375**2 * 5.0 / (i + 1) for i in range(6)], rel=1e-5
    )
    # the friction loss too: robosuite's 0.1 scaled alike, not the URDF's 1-2 N m; damping kept
    elems = {j.get("name"): j for j in ET.fromstring(arm.robot_xml).iter("joint")}
    assert [float(elems[j].get("frictionloss", "nan")) for j in joints] == pytest.approx(
        [0.375**2 * 0.1] * 6, rel=1e-5
    )
    assert [float(elems[j].get("damping", "nan")) for j in joints] == [1.0, 2.0, 1.0, 1.0, 1.0, 1.0]


def test_fixed_jaw_on_the_hand_link() -> None:
    """SO-101's fixed jaw is a collision geom of its wrist link (``gripper_link``, beside the wrist
    servo): the fixed pad is the geom nearest the TCP, not every geom of the link. Both jaws are
    split into convex pieces, and the pads are the pieces nearest the TCP."""
    arm = compile_arm_so101()
    fixed, moving = arm.gripper_pads
    # wrist_roll_follower (the jaw), not the STS3215 servo: one piece of it, the nearest
    assert len(fixed) == 1 and fixed[0].startswith("gripper_link_col1_part")
    assert moving and all(g.startswith("moving_jaw_so101_v1_link_col0_part") for g in moving)
    xml = arm.gripper_xml
    assert 'name="gripper_link_col1"' not in xml and 'name="gripper_link_col0_part0"' in xml


def compile_arm_so101() -> Any:
    from xembody.sim.urdf_mjcf import compile_arm

    return compile_arm(
        SO101, base_link="base_link", ee_link="gripper_frame_link", joint_names=SO101_JOINTS,
        own_gripper=("gripper",), T_ee_tcp=np.eye(4),
    )  # fmt: skip


def test_own_jaw_that_does_not_hold_refused(user_registry: Path) -> None:
    """SO-101's own jaw with the TCP at ``gripper_frame_link`` (no ``--tcp-offset``) and opened its
    full 110 deg: the check's drive finds that it does not hold the 42 mm cube; refused with the
    numbers, nothing written."""
    with pytest.raises(ConfigError) as err:
        _register(
            "so_jaw", SO101, "gripper_frame_link", gripper="urdf", gripper_joints=("gripper",),
            gripper_width=None,
        )  # fmt: skip
    msg = _one_line(err.value)
    assert re.search(
        r"gripper: does not hold the 42 mm cube: lifted 50 mm, the cube rose [\d.]+ mm", msg
    )
    assert "nothing written" in msg
    assert not user_registry.exists()


#: SO-101's own jaw as README "Simulate your own URDF robot" registers it: the TCP 25 mm from the
#: fixed jaw's face and 18 mm back from its tip; opened to 0.8 rad of its 1.75.
SO101_JAW = dict(
    gripper="urdf", gripper_joints=("gripper",), gripper_width=None,
    gripper_qpos=(-0.17, 0.8), tcp_offset=Transform((-0.025, 0.0, -0.012)),
)  # fmt: skip


def test_an_arm_overlapping_the_mount_is_released_from_it(user_registry: Path) -> None:
    """SO-101's shoulder sinks 13.8 mm into robosuite's pedestal at every joint configuration:
    that pair stops colliding, and the pan joint, locked by the contact's friction before (a
    6 cm move sideways made 12 mm), follows the common action."""
    import xembody.envs as envs

    cfg = _register("so_jaw_arm", SO101, "gripper_frame_link", **SO101_JAW).config
    assert cfg.gripper.width_range == pytest.approx((0.0029, 0.068), abs=1e-3)
    env = envs.make("LiftLow", "so_jaw_arm", obs_mode="lowdim")
    try:
        [overlap] = env.overlaps
        assert (overlap.body1, overlap.body2) == ("robot0_shoulder_link", "fixed_mount0_pedestal")
        assert overlap.depth == pytest.approx(0.0138, abs=1e-3)
        obs, _ = env.reset(seed=0)
        y0 = float(obs["state"][1])
        move = np.zeros(7, np.float32)
        move[6] = 1.0
        move[1] = 0.1  # 5 mm per step
        for _ in range(12):
            obs, *_ = env.step(move)
        move[1] = 0.0
        for _ in range(10):
            obs, *_ = env.step(move)
        assert float(obs["state"][1]) - y0 == pytest.approx(0.06, abs=0.005)
        # 5-DoF: droll is masked in its entry, so the calibration does not command it
        from xembody.envs.calibration import calibrate

        # in free space (the cube moved aside), with its friction scaled with its armature
        report = calibrate("so_jaw_arm", axes=("x", "y", "roll"), env=env)
        assert [r.axis for r in report.rows] == ["x", "y"]
        assert report.passed, report.failures
    finally:
        env.close()
    panda = envs.make("Lift", "panda", obs_mode="lowdim")  # a built-in keeps every contact
    assert panda.overlaps == ()  # and robosuite's gains
    assert np.allclose(
        panda.rs_env.robots[0].part_controllers["right"].kp, [1000.0] * 3 + [200.0] * 3
    )
    panda.close()


def test_gripper_not_found(user_registry: Path) -> None:
    with pytest.raises(XEmbodyError) as err:
        _register("arm_c", UR3, "tool0", gripper="urdf", gripper_joints=("finger_joint",))
    assert "finger_joint" in _one_line(err.value)
    assert not user_registry.exists()


def test_cli_error_is_one_line(
    user_registry: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from xembody.cli import main

    urdf = _edited(tmp_path, lambda t: t.replace("collision/base.stl", "collision/none.stl"))
    rc = main(["robots", "register", "arm_d", "--urdf", str(urdf), "--ee-link", "tool0",
               "--simulate"])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("error: ")
    assert "link 'base_link': mesh file" in err[0]
    assert not user_registry.exists()


def test_unreachable_task_refused_before_collection(user_registry: Path, tmp_path: Path) -> None:
    """UR3 (500 mm reach) mounted where every arm is: the far Lift cubes are out of its reach."""
    from xembody.collect.collector import CollectConfig, collect
    from xembody.collect.worker import WorkerOptions

    result = _register("short_arm", UR3, "tool0")
    assert result.config.simulator is not None
    assert result.config.simulator.backend == "mujoco_urdf"
    out = tmp_path / "raw"
    config = CollectConfig(
        tasks=("Lift",), robots=("short_arm",), episodes=2, sessions=1, workers=1, out=str(out),
        options=WorkerOptions(image_size=32, cameras=(), failure_fraction=0.0), seed=0,
    )  # fmt: skip
    with pytest.raises(EnvError) as err:
        collect(config, progress=False)
    msg = _one_line(err.value)
    assert "robot 'short_arm' cannot do task 'Lift'" in msg and "out of reach" in msg
    assert not out.exists()


def test_simulated_registration_needs_identity_base(user_registry: Path) -> None:
    with pytest.raises(XEmbodyError, match="--base-transform"):
        _register("arm_e", UR3, "tool0", base_transform=Transform((0.0, 0.0, 0.1)))
    assert not user_registry.exists()


def test_simulator_spec_validation() -> None:
    from xembody.robots.config import SimulatorSpec

    with pytest.raises(ConfigError, match=r"simulator\.init_qpos"):
        SimulatorSpec(backend="mujoco_urdf", robot="Arm", gripper="PandaGripper")
    with pytest.raises(ConfigError, match=r"simulator\.gripper"):
        SimulatorSpec(backend="mujoco_urdf", robot="Arm", init_qpos=(0.0,))
    with pytest.raises(ConfigError, match=r"simulator\.backend"):
        SimulatorSpec(backend="bullet", robot="Arm")
