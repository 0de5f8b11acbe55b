"""``xembody robots register``: real arms into a temporary registry, every bad input refused with
one ``error:`` line and the registry left byte-identical, concurrent registrations, atomic writes."""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import shutil
import stat
import subprocess
import sys
import sysconfig
from collections.abc import Callable
from pathlib import Path

import _child
import numpy as np
import pytest

from xembody._atomic import atomic_write_bytes, atomic_write_text, lock_path, locked
from xembody.cli import main
from xembody.errors import ConfigError, XEmbodyError
from xembody.robots import registry
from xembody.robots.config import RobotConfig
from xembody.robots.register import (
    WORKSPACE_FRACTIONS,
    estimate_workspace,
    register_robot,
    resolve_registry_path,
    urdf_entry,
)
from xembody.robots.registry import load_registry, read_registry_file
from xembody.robots.transforms import Transform

BAD = Path(__file__).parent / "bad_inputs"
GOOD = BAD / "good_arm.urdf"
ERD = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"


@pytest.fixture
def builtin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A built-in registry holding one robot, 'toy6' (so the tests do not depend on which robots
    the package ships)."""
    d = tmp_path / "builtin"
    d.mkdir()
    shutil.copy(GOOD, d / "good_arm.urdf")
    shutil.copy(BAD / "registry_valid.json", d / "embodiment_registry.json")
    monkeypatch.setattr(registry, "BUILTIN_REGISTRY", d / "embodiment_registry.json")
    monkeypatch.delenv(registry.REGISTRY_ENV, raising=False)
    return d / "embodiment_registry.json"


@pytest.mark.parametrize(
    ("name", "rel", "ee", "extra", "dof"),
    [
        ("ur3", "ur_description/urdf/ur3_robot.urdf", "tool0", {"gripper_width": (0.0, 0.0)}, 6),
        (
            "so101",
            "so_arm_description/urdf/so101.urdf",
            "gripper_frame_link",
            {"gripper_width": (0.0, 0.04), "gripper_joints": ["gripper"], "control_hz": 30},
            5,
        ),
        (
            "z1",
            "z1_description/urdf/z1.urdf",
            "gripperStator",
            {"gripper_width": (0.0, 0.08), "gripper_joints": ["jointGripper"]},
            6,
        ),
    ],
)
def test_register_example_robots_then_fk(
    builtin: Path, tmp_path: Path, name: str, rel: str, ee: str, extra: dict, dof: int
) -> None:
    import pytorch_kinematics as pk
    import torch

    from xembody.robots.kinematics import kinematics_for

    reg = tmp_path / "user.json"
    base = Transform((0.1, 0.0, 0.05), (0.0, 0.0, math.sin(0.3), math.cos(0.3)))
    tcp = Transform((0.0, 0.0, 0.05))
    result = register_robot(
        name, urdf=ERD / rel, ee_link=ee, registry=reg, base_transform=base, tcp_offset=tcp, **extra
    )
    assert result.workspace_estimated
    config = load_registry(reg)[name]
    assert config == result.config and config.dof == dof
    assert config.urdf == f"package:example-robot-data/{rel}"
    assert config.workspace == estimate_workspace(result.report.reach)
    # FK agrees with pytorch-kinematics' (an independent URDF parser; float32 floor)
    kin = kinematics_for(config)
    rng = np.random.default_rng(1)
    lo, hi = np.array(config.joint_limits).T
    q = rng.uniform(lo, hi, size=(16, dof))
    T = kin.fk(q)
    assert T.shape == (16, 4, 4)
    with contextlib.redirect_stderr(io.StringIO()):
        chain = pk.build_serial_chain_from_urdf((ERD / rel).read_bytes(), ee, config.base_link)
    chain = chain.to(dtype=torch.float64)
    perm = [config.joint_names.index(n) for n in chain.get_joint_parameter_names()]
    with torch.no_grad():
        T_ee = chain.forward_kinematics(torch.tensor(q[:, perm])).get_matrix().numpy()
    np.testing.assert_allclose(T, base.matrix @ T_ee @ tcp.matrix, rtol=0, atol=1e-6)
    np.testing.assert_allclose(config.T_canonical_urdfbase.matrix, base.matrix, atol=1e-12)
    np.testing.assert_allclose(config.T_ee_tcp.matrix, tcp.matrix, atol=1e-12)
    assert np.linalg.norm(T[:, :3, 3], axis=1).max() <= result.report.reach + 1e-9


def test_gripper_and_mask_from_urdf(builtin: Path, tmp_path: Path) -> None:
    reg = tmp_path / "user.json"

    def with_gripper(name: str, rel: str, ee: str, width: float, joint: str) -> RobotConfig:
        return register_robot(
            name, urdf=ERD / rel, ee_link=ee, gripper_width=(0.0, width),
            gripper_joints=[joint], registry=reg,
        ).config  # fmt: skip

    so = with_gripper(
        "so101", "so_arm_description/urdf/so101.urdf", "gripper_frame_link", 0.04, "gripper"
    )
    assert (so.gripper.type, so.gripper.qpos_closed, so.gripper.qpos_open) == (
        "parallel",
        -0.174533,
        1.74533,
    )
    assert so.action_mask == (True, True, True, False, True, True, True)
    z1 = with_gripper("z1", "z1_description/urdf/z1.urdf", "gripperStator", 0.08, "jointGripper")
    assert (z1.gripper.qpos_closed, z1.gripper.qpos_open) == (0.0, -1.5707)  # nearer zero: closed
    bare = register_robot(
        "toy_bare", urdf=GOOD, ee_link="tool", gripper_width=(0, 0), registry=reg
    ).config
    assert bare.gripper.type == "none" and bare.action_mask[6] is False
    fingers = register_robot(
        "toy_width", urdf=GOOD, ee_link="tool", gripper_width=(0.01, 0.05), registry=reg
    ).config
    assert fingers.gripper.type == "parallel" and fingers.gripper.joint_names == ()
    manual = register_robot(
        "toy_qpos",
        urdf=GOOD,
        ee_link="tool",
        gripper_width=(0, 0.08),
        gripper_joints=["finger_joint"],
        gripper_qpos=(0.04, 0.0),
        registry=reg,
    ).config
    assert (manual.gripper.qpos_closed, manual.gripper.qpos_open) == (0.04, 0.0)
    assert sorted(load_registry(reg).names) == sorted(
        ["toy6", "so101", "z1", "toy_bare", "toy_width", "toy_qpos"]
    )


def test_workspace_rule() -> None:
    assert estimate_workspace(1.0) == ((0.2, 0.7), (-0.4, 0.4), (0.0, 0.58))
    assert estimate_workspace(0.545) == ((0.11, 0.38), (-0.21, 0.21), (0.0, 0.31))
    far = np.array([max(abs(a), abs(b)) for a, b in WORKSPACE_FRACTIONS])
    assert np.linalg.norm(far) <= 1.0  # the box's farthest corner lies inside the reach
    with pytest.raises(ConfigError, match=r"reach: expected a positive distance"):
        estimate_workspace(0.0)


def test_urdf_stored_absolute_outside_packages(
    builtin: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "arms").mkdir()
    shutil.copy(GOOD, tmp_path / "arms" / "toy.urdf")
    monkeypatch.chdir(tmp_path / "arms")
    reg = tmp_path / "user.json"
    register_robot(
        "toy_abs", urdf="toy.urdf", ee_link="tool", gripper_width=(0, 0.05), registry=reg
    )
    stored = json.loads(reg.read_text())["embodiments"]["toy_abs"]["urdf"]
    assert stored == str((tmp_path / "arms" / "toy.urdf").resolve())
    monkeypatch.chdir("/")
    assert load_registry(reg)["toy_abs"].urdf_path.is_file()
    assert urdf_entry(ERD / "panda_description/urdf/panda.urdf") == (
        "package:example-robot-data/panda_description/urdf/panda.urdf"
    )


def test_registry_path_rules(
    builtin: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    with pytest.raises(ConfigError, match=r"--registry: no user registry given; pass --registry"):
        resolve_registry_path(None)
    monkeypatch.setenv(registry.REGISTRY_ENV, str(tmp_path / "env.json"))
    assert resolve_registry_path(None) == tmp_path / "env.json"
    assert resolve_registry_path(tmp_path / "x.json") == tmp_path / "x.json"
    monkeypatch.setenv(registry.REGISTRY_ENV, str(builtin))
    with pytest.raises(ConfigError, match=r"XEMBODY_REGISTRY: points at the built-in registry"):
        resolve_registry_path(None)
    # named explicitly, the built-in file may be written (and its own names still collide)
    before = builtin.read_bytes()
    with pytest.raises(
        ConfigError, match=r"name: 'toy6' is already registered in .*embodiment_registry"
    ):
        register_robot("toy6", urdf=GOOD, ee_link="tool", gripper_width=(0, 0), registry=builtin)
    assert builtin.read_bytes() == before
    register_robot("toy_new", urdf=GOOD, ee_link="tool", gripper_width=(0, 0), registry=builtin)
    assert set(read_registry_file(builtin)) == {"toy6", "toy_new"}


# ----------------------------------------------------------------- CLI errors, file untouched
def _cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def _base(reg: Path, name: str = "toy_new", urdf: Path = GOOD) -> list[str]:
    return [
        "robots",
        "register",
        name,
        "--urdf",
        str(urdf),
        "--ee-link",
        "tool",
        "--registry",
        str(reg),
    ]


def _seeded_registry(tmp_path: Path) -> Path:
    reg = tmp_path / "user.json"
    register_robot("toy_old", urdf=GOOD, ee_link="tool", gripper_width=(0, 0.08), registry=reg)
    return reg


CLI_CASES: list[tuple[str, Callable[[Path], list[str]], str]] = [
    ("malformed XML", lambda r: [*_base(r, urdf=BAD / "malformed.urdf"), "--gripper-width", "0", "0.08"], r"malformed\.urdf:65: malformed XML"),
    ("empty URDF", lambda r: [*_base(r, urdf=BAD / "empty.urdf"), "--gripper-width", "0", "0.08"], r"empty\.urdf: file is empty"),
    ("unknown ee", lambda r: [*_base(r)[:5], "--ee-link", "tol", "--registry", str(r), "--gripper-width", "0", "0.08"], r"good_arm\.urdf: ee_link 'tol' is not a link of this URDF \(did you mean 'tool'\?\)"),
    ("not connected", lambda r: [*_base(r, urdf=BAD / "not_connected.urdf")[:5], "--ee-link", "island_ee", "--base-link", "base", "--registry", str(r), "--gripper-width", "0", "0.08"], r"not_connected\.urdf: no serial chain from base_link 'base' to ee_link 'island_ee'"),
    ("NaN limits", lambda r: [*_base(r, urdf=BAD / "nan_limits.urdf"), "--gripper-width", "0", "0.08"], r"nan_limits\.urdf:26: joint 'j3'"),
    ("inverted limits", lambda r: [*_base(r, urdf=BAD / "inverted_limits.urdf"), "--gripper-width", "0", "0.08"], r"inverted_limits\.urdf:33: joint 'j4' .*inverted limits"),
    ("duplicate joints", lambda r: [*_base(r, urdf=BAD / "duplicate_joint.urdf"), "--gripper-width", "0", "0.08"], r"duplicate_joint\.urdf:33: duplicate joint name 'j2'"),
    ("zero DoF", lambda r: [*_base(r, urdf=BAD / "zero_dof.urdf"), "--gripper-width", "0", "0.08"], r"zero_dof\.urdf: zero DoF"),
    ("builtin name", lambda r: [*_base(r, name="toy6"), "--gripper-width", "0", "0.08"], r"name: 'toy6' is already registered as a built-in robot"),
    ("user name", lambda r: [*_base(r, name="toy_old"), "--gripper-width", "0", "0.08"], r"name: 'toy_old' is already registered in .*user\.json"),
    ("OXE name", lambda r: [*_base(r, name="bridge"), "--gripper-width", "0", "0.08"], r"name: 'bridge' is an Open X-Embodiment dataset name"),
    ("bad name", lambda r: [*_base(r, name="My-Arm"), "--gripper-width", "0", "0.08"], r"name: expected lowercase letters, digits and '_'.*found 'My-Arm'"),
    ("negative width", lambda r: [*_base(r), "--gripper-width", "-0.01", "0.08"], r"--gripper-width: widths must be >= 0 m, found -0\.01 0\.08"),
    ("inverted width", lambda r: [*_base(r), "--gripper-width", "0.08", "0.01"], r"--gripper-width: MIN 0\.08 is greater than MAX 0\.01"),
    ("width not a number", lambda r: [*_base(r), "--gripper-width", "0", "wide"], r"--gripper-width: expected a number, found 'wide'"),
    ("control-hz 0", lambda r: [*_base(r), "--gripper-width", "0", "0.08", "--control-hz", "0"], r"--control-hz: expected a positive rate in Hz, found 0"),
    ("control-hz nan", lambda r: [*_base(r), "--gripper-width", "0", "0.08", "--control-hz", "nan"], r"--control-hz: expected a finite number, found 'nan'"),
    ("workspace inverted", lambda r: [*_base(r), "--gripper-width", "0", "0.08", "--workspace", "0.8", "0.2", "-0.3", "0.3", "0", "0.5"], r"--workspace: XMIN 0\.8 must be less than XMAX 0\.2"),
    ("base quaternion", lambda r: [*_base(r), "--gripper-width", "0", "0.08", "--base-transform", "0", "0", "0", "0", "0", "0", "2"], r"--base-transform: quaternion QX QY QZ QW must have unit norm, found 2"),
    ("tcp arity", lambda r: [*_base(r), "--gripper-width", "0", "0.08", "--tcp-offset", "0", "0", "0.1", "0", "0"], r"--tcp-offset: expected X Y Z \[QX QY QZ QW\] \(3 or 7 numbers\), found 5"),
    ("unknown gripper joint", lambda r: [*_base(r), "--gripper-width", "0", "0.08", "--gripper-joints", "finger"], r"good_arm\.urdf: no joint named 'finger' \(did you mean 'finger_joint'\?\)"),
    ("gripper joint in arm", lambda r: [*_base(r), "--gripper-width", "0", "0.08", "--gripper-joints", "j6"], r"good_arm\.urdf:47: gripper joint 'j6' is an arm joint of the chain"),
    ("fixed gripper joint", lambda r: [*_base(r), "--gripper-width", "0", "0.08", "--gripper-joints", "tool_fixed"], r"gripper joint 'tool_fixed' is fixed, expected a movable joint"),
    ("joints without width", lambda r: [*_base(r), "--gripper-width", "0", "0", "--gripper-joints", "finger_joint"], r"gripper_width: 0 0 declares no gripper, but gripper_joints were given"),
    ("missing urdf", lambda r: [*_base(r, urdf=BAD / "nope.urdf"), "--gripper-width", "0", "0.08"], r"nope\.urdf: URDF file not found"),
]  # fmt: skip


@pytest.mark.parametrize(("label", "make_args", "match"), CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_cli_bad_input_one_error_line_registry_untouched(
    builtin: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    label: str,
    make_args: Callable[[Path], list[str]],
    match: str,
) -> None:
    reg = _seeded_registry(tmp_path)
    before = reg.read_bytes()
    code, out, err = _cli(make_args(reg), capsys)
    assert code == 2, (label, out, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert re.search(match, lines[0]), lines[0]
    assert "Traceback" not in err and out == ""
    assert reg.read_bytes() == before


@pytest.mark.parametrize(
    ("corpus", "match"),
    [
        ("registry_not_json.json", r"user\.json: not valid JSON \(line 1, column 64"),
        ("registry_wrong_schema.json", r"user\.json: field 'schema': expected version 1, found 2"),
        ("registry_duplicate_names.json", r"user\.json: duplicate name 'toy6' in the registry"),
        ("registry_missing_field.json", r"user\.json: entry 'toy6', field 'ee_link': missing"),
        ("registry_oxe_name.json", r"user\.json: entry 'bridge': name collides with an Open X"),
    ],
)
def test_cli_broken_user_registry_is_refused_untouched(
    builtin: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], corpus: str, match: str
) -> None:
    reg = tmp_path / "user.json"
    shutil.copy(BAD / corpus, reg)
    shutil.copy(GOOD, tmp_path / "good_arm.urdf")
    before = reg.read_bytes()
    code, _, err = _cli([*_base(reg), "--gripper-width", "0", "0.08"], capsys)
    assert code == 2
    assert len(err.splitlines()) == 1 and re.search(match, err), err
    assert reg.read_bytes() == before


def test_cli_three_problem_registry_lists_all(
    builtin: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    reg = tmp_path / "user.json"
    shutil.copy(BAD / "registry_three_problems.json", reg)
    shutil.copy(GOOD, tmp_path / "good_arm.urdf")
    before = reg.read_bytes()
    code, _, err = _cli([*_base(reg), "--gripper-width", "0", "0.08"], capsys)
    assert code == 2 and err.startswith("error: ") and "3 problems:" in err
    assert all(f"entry 'toy_{k}'" in err for k in "abc")
    assert reg.read_bytes() == before


def test_cli_success_prints_summary(
    builtin: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    reg = tmp_path / "user.json"
    args = [
        *_base(reg, name="so101", urdf=ERD / "so_arm_description/urdf/so101.urdf")[:5],
        "--ee-link", "gripper_frame_link", "--registry", str(reg),
        "--gripper-width", "0", "0.04", "--gripper-joints", "gripper", "--control-hz", "30",
        "--base-transform", "0", "0", "0.01", "0", "0", "0.7071", "0.7071",
        "--tcp-offset", "0", "0", "0.02", "--description", "SO-101 arm",
    ]  # fmt: skip
    code, out, err = _cli(args, capsys)
    assert code == 0, err
    for needle in (
        "registered  'so101'",
        "DoF         5",
        "reach",
        "workspace",
        "warning     5-DoF",
    ):
        assert needle in out
    config = load_registry(reg)["so101"]
    assert config.control_hz == 30 and config.description == "SO-101 arm"
    assert config.T_ee_tcp.translation == (0.0, 0.0, 0.02)
    np.testing.assert_allclose(np.linalg.norm(config.T_canonical_urdfbase.quaternion_xyzw), 1.0)
    # the mask is judged for top-down grasps in front (canonical x > 0): with the base turned
    # 90 deg the arm pans to face +x there, and droll is still the dim it cannot realise
    assert config.action_mask == (True, True, True, False, True, True, True)
    code, out, _ = _cli(["robots", "list", "--registry", str(reg)], capsys)
    assert code == 0 and "so101" in out and "toy6" in out


def test_cli_subprocess_no_traceback(builtin: Path, tmp_path: Path) -> None:
    reg = tmp_path / "user.json"
    env = {**os.environ, "XEMBODY_REGISTRY": str(reg)}
    args = [sys.executable, "-m", "xembody", "robots", "register", "toy_x", "--urdf", str(GOOD)]
    args += ["--ee-link", "tool", "--gripper-width", "0", "0.08", "--control-hz", "0"]
    proc = subprocess.run(args, capture_output=True, text=True, env=env)
    assert proc.returncode == 2
    assert proc.stderr == "error: --control-hz: expected a positive rate in Hz, found 0\n"
    assert not reg.exists()


# --------------------------------------------------------------------------- concurrency
def test_concurrent_registrations_lose_nothing(tmp_path: Path) -> None:
    """Eight real processes, each released at the same moment, register one robot each."""
    reg, go = tmp_path / "user.json", tmp_path / "go"
    names = [f"arm_{i}" for i in range(8)]
    ready = [tmp_path / f"ready_{n}" for n in names]
    procs = [
        _child.start("register", str(reg), n, str(GOOD), str(go), str(r))
        for n, r in zip(names, ready, strict=True)
    ]
    try:
        assert all(_child.wait_for(r) for r in ready)  # all imported, all waiting
        go.touch()
        errors = [p.communicate(timeout=120)[1] for p in procs]
    finally:
        for p in procs:
            p.kill()
    assert [p.returncode for p in procs] == [0] * 8, errors
    assert sorted(read_registry_file(reg)) == names
    assert not list(tmp_path.glob(".user.json.*.tmp"))


# ---------------------------------------------------------------------------- _atomic
def test_atomic_write_replaces_keeps_mode_and_leaves_no_temp(tmp_path: Path) -> None:
    target = tmp_path / "f.txt"
    atomic_write_text(target, "one")
    assert target.read_text() == "one"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask
    target.chmod(0o600)
    atomic_write_bytes(target, b"two")
    assert target.read_bytes() == b"two" and stat.S_IMODE(target.stat().st_mode) == 0o600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.txt"]
    with pytest.raises(XEmbodyError, match=r"cannot write, directory .*nodir does not exist"):
        atomic_write_text(tmp_path / "nodir" / "f.txt", "x")


def test_locked_excludes_other_holders(tmp_path: Path) -> None:
    target = tmp_path / "reg.json"
    assert lock_path(target) == tmp_path / "reg.json.lock"
    ready, release = tmp_path / "ready", tmp_path / "release"
    holder = _child.start("hold", str(target), str(ready), str(release))
    try:
        assert _child.wait_for(ready)
        with (
            pytest.raises(
                XEmbodyError, match=r"could not acquire the lock .*reg\.json\.lock within 0\.2 s"
            ),
            locked(target, timeout=0.2),
        ):
            pass
    finally:
        release.touch()
        holder.communicate(timeout=60)
    assert holder.returncode == 0
    with locked(target, timeout=5) as lock_file:
        assert lock_file.exists()


def test_scratch_directory_is_removed_before_and_after_the_block(tmp_path: Path) -> None:
    from xembody._atomic import scratch_directory

    left = tmp_path / ".scratch"
    (left / "old").mkdir(parents=True)  # what an interrupted run left
    with scratch_directory(left) as scratch:
        assert scratch == left and not scratch.exists()
        (scratch / "part").mkdir(parents=True)
    assert not left.exists()
    with pytest.raises(OSError, match="injected"), scratch_directory(left) as scratch:
        scratch.mkdir()
        raise OSError("injected")
    assert not left.exists()
