"""A URDF's own gripper of every common kind works in the simulator: it registers (``register
--simulate``, whose check drives the gripper), its width is the physical gap, and its expert
lifts the cube; a gripper that cannot open is refused with the numbers, nothing written.

Kinds: Panda's two prismatic fingers, the second mimicking the first (example-robot-data's
panda.urdf as it is); the same fingers actuated independently (its ``<mimic>`` removed); two
revolute fingers coupled by a mimic with a multiplier and an offset (written here, on Panda's
arm). The one moving jaw (z1) is tests/sim/test_urdf_sim.py's.
"""

from __future__ import annotations

import re
import sysconfig
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from xembody.errors import ConfigError, URDFError
from xembody.robots.config import RobotConfig
from xembody.robots.registry import REGISTRY_ENV
from xembody.robots.transforms import Transform
from xembody.sim.register import register_simulated_robot

ERD = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
PANDA = ERD / "panda_description/urdf/panda.urdf"
#: the TCP between Panda's fingertips, in its hand link (the fingers close along its y)
PANDA_TCP = Transform((0.0, 0.0, 0.1034))

pytestmark = pytest.mark.skipif(not PANDA.is_file(), reason="example-robot-data not installed")


@pytest.fixture
def user_registry(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    path = tmp_path / "registry.json"
    monkeypatch.setenv(REGISTRY_ENV, str(path))
    monkeypatch.setenv("MUJOCO_GL", "egl")
    return path


def _panda(tmp_path: Path, edit: Any = None) -> Path:
    """A copy of panda.urdf with absolute mesh paths, ``edit``-ed (text -> text)."""
    text = PANDA.read_text().replace("package://example-robot-data/robots/", f"{ERD}/")
    out = tmp_path / "panda_edited.urdf"
    out.write_text(edit(text) if edit else text)
    return out


def _register(name: str, urdf: Path, joints: tuple[str, ...], **kw: Any) -> RobotConfig:
    kw.setdefault("tcp_offset", PANDA_TCP)
    return register_simulated_robot(
        name, urdf=urdf, ee_link="panda_hand", gripper="urdf", gripper_joints=joints, **kw
    ).config


def test_mimic_fingers(user_registry: Path, expert_wins: Callable[..., int]) -> None:
    """Panda's own fingers, ``panda_finger_joint2`` mimicking ``panda_finger_joint1`` (listed
    alone): the follower joins the gripper with its own closed/open positions, is coupled by an
    equality and has no servo; the width is the physical gap (0-80 mm, measured); the check drove
    the gripper (open 80 mm, closed, on the 42 mm cube, lifted); the expert lifts 9 of 10."""
    import mujoco

    import xembody.envs as envs
    from xembody.sim.gripper_drive import drive_gripper

    cfg = _register("mimic_hand", PANDA, ("panda_finger_joint1",))  # its check drove the gripper
    g = cfg.gripper
    assert g.joint_names == ("panda_finger_joint1", "panda_finger_joint2")
    assert g.joint_qpos == ((0.0, 0.04), (0.0, 0.04))
    assert g.width_range == pytest.approx((0.0, 0.08), abs=1e-3)
    drive = drive_gripper(cfg)
    assert drive.passed, drive.failures
    assert drive.kind == "two fingers, mimic (prismatic)"
    assert drive.open_gap == pytest.approx(0.08, abs=2e-3)
    assert drive.closed_gap < 2e-3 and drive.rise > 0.04
    assert abs(drive.held_gap - drive.held_width) < 2e-3 and 0.04 < drive.held_width < 0.046
    env = envs.make("Lift", "mimic_hand", obs_mode="lowdim")
    try:
        m = env.model
        servos = [m.actuator(i).name for i in range(m.nu) if "gripper" in m.actuator(i).name]
        assert servos == ["gripper0_right_gripper_panda_finger_joint1"]
        [eq] = range(m.neq)
        assert m.eq_type[eq] == mujoco.mjtEq.mjEQ_JOINT
        assert m.eq_data[eq, :2] == pytest.approx([0.0, 1.0])  # offset, multiplier
        obs, _ = env.reset(seed=0)
        assert obs["state"][7] == pytest.approx(0.08, abs=2e-3)  # open: 80 mm
        assert expert_wins(env) >= 9
    finally:
        env.close()


def test_independent_fingers(
    user_registry: Path, tmp_path: Path, expert_wins: Callable[..., int]
) -> None:
    """The same fingers without ``<mimic>``, both listed: each has a servo; two fingers that stop
    off-centre on the cube still read their gap (the mean of the joints); the expert lifts 9/10."""
    import xembody.envs as envs

    urdf = _panda(tmp_path, lambda t: t.replace('<mimic joint="panda_finger_joint1"/>', ""))
    cfg = _register("two_servos", urdf, ("panda_finger_joint1", "panda_finger_joint2"))
    assert cfg.gripper.joint_qpos == ((0.0, 0.04), (0.0, 0.04))
    env = envs.make("Lift", "two_servos", obs_mode="lowdim")
    try:
        m = env.model
        assert m.neq == 0
        servos = [m.actuator(i).name for i in range(m.nu) if "gripper" in m.actuator(i).name]
        assert len(servos) == 2
        assert expert_wins(env) >= 9
    finally:
        env.close()
    from xembody.normalize.state import gripper_widths

    off_centre = np.array([[0.011, 0.030]])  # 11 + 30 mm of travel: a 41 mm gap
    assert gripper_widths(cfg, off_centre, (1,))[0] == pytest.approx(0.041, abs=1e-3)


def _revolute_fingers(text: str) -> str:
    """Panda's hand with two revolute fingers instead of its prismatic ones: box fingers on
    hinges 45 mm either side of the hand's centre, swinging about the hand's x; the right one
    mimics the left with multiplier -1 and offset 0.1 rad, its zero turned by the same 0.1 rad."""
    root = ET.fromstring(text)
    for el in list(root):
        name = el.get("name", "")
        if name in ("panda_leftfinger", "panda_rightfinger") or name.startswith("panda_finger"):
            root.remove(el)
    inertial = (
        '<inertial><origin xyz="0 0 0.03"/><mass value="0.05"/>'
        '<inertia ixx="2e-5" iyy="2e-5" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>'
    )
    box = '<collision><origin xyz="0 0 0.03"/><geometry><box size="0.02 0.01 0.06"/></geometry></collision>'
    extra = f"""
    <link name="finger_l">{inertial}{box}</link>
    <link name="finger_r">{inertial}{box}</link>
    <joint name="hinge_l" type="revolute">
      <parent link="panda_hand"/><child link="finger_l"/>
      <origin xyz="0 0.045 0.06" rpy="0 0 0"/><axis xyz="1 0 0"/>
      <limit lower="0" upper="0.75" effort="10" velocity="2"/>
    </joint>
    <joint name="hinge_r" type="revolute">
      <parent link="panda_hand"/><child link="finger_r"/>
      <origin xyz="0 -0.045 0.06" rpy="-0.1 0 0"/><axis xyz="1 0 0"/>
      <limit lower="-0.65" upper="0.1" effort="10" velocity="2"/>
      <mimic joint="hinge_l" multiplier="-1" offset="0.1"/>
    </joint>"""
    for el in ET.fromstring(f"<r>{extra}</r>"):
        root.append(el)
    return ET.tostring(root, encoding="unicode")


def test_revolute_mimic_fingers(
    user_registry: Path, tmp_path: Path, expert_wins: Callable[..., int]
) -> None:
    """Two revolute fingers, the right one mimicking the left (multiplier -1, offset 0.1 rad): the
    mimic's positions, its equality's polycoef, the measured gap (80 mm open, not linear in the
    angle: a gap curve), the check's drive and the expert (9 of 10)."""
    import xembody.envs as envs

    urdf = _panda(tmp_path, _revolute_fingers)
    cfg = _register(
        "hinged",
        urdf,
        ("hinge_l",),
        gripper_qpos=(0.75, 0.0),
        tcp_offset=Transform((0.0, 0.0, 0.113)),
    )
    g = cfg.gripper
    assert g.joint_names == ("hinge_l", "hinge_r")
    assert g.qpos_closed == pytest.approx(0.75) and g.qpos_open == pytest.approx(0.0)
    assert g.joint_qpos[1] == pytest.approx((-0.65, 0.1))  # 0.1 - q
    assert g.width_range[1] == pytest.approx(0.08, abs=3e-3) and g.width_range[0] < 5e-3
    assert len(g.gap_curve) > 2
    env = envs.make("Lift", "hinged", obs_mode="lowdim")
    try:
        m = env.model
        [eq] = range(m.neq)
        assert m.eq_data[eq, :2] == pytest.approx([0.1, -1.0])
        assert expert_wins(env) >= 9
    finally:
        env.close()


def test_gripper_that_does_not_open_is_refused(user_registry: Path, tmp_path: Path) -> None:
    """Panda's fingers with a broken actuator (the URDF's effort 0.001 N: the servo cannot move
    them): ``register --simulate`` refuses it with the check's numbers, nothing written."""
    urdf = _panda(tmp_path, lambda t: t.replace('effort="100"', 'effort="0.001"'))
    with pytest.raises(ConfigError) as err:
        _register("stuck", urdf, ("panda_finger_joint1",))
    msg = str(err.value)
    assert "\n" not in msg and "nothing written" in msg
    assert re.search(r"gripper: fully (open|closed): the state's width .* reads [\d.]+ mm", msg)
    assert "does not hold" in msg
    assert not user_registry.exists()


def test_broken_mimic_is_refused(tmp_path: Path) -> None:
    """A follower whose mimic takes it outside its own limits (Panda's finger 2 mimicking finger 1
    with multiplier -1, its range 0-40 mm) is refused at registration, naming the line and the
    numbers: in the simulator the coupling would fight the limit and the gripper not open."""
    from xembody.robots.register import build_config

    urdf = _panda(
        tmp_path,
        lambda t: t.replace(
            '<mimic joint="panda_finger_joint1"/>',
            '<mimic joint="panda_finger_joint1" multiplier="-1"/>',
        ),
    )
    with pytest.raises(URDFError) as err:
        build_config(
            "bad_mimic", urdf=urdf, ee_link="panda_hand", gripper_width=(0.0, 0.08),
            gripper_joints=("panda_finger_joint1",),
        )  # fmt: skip
    msg = str(err.value)
    assert re.search(r"panda_edited\.urdf:\d+: gripper joint 'panda_finger_joint2' mimics", msg)
    assert "from 0 to -0.04, outside its <limit> [0, 0.04]" in msg
