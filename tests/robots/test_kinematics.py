"""URDF kinematics: FK shapes and batching, float64 FK vs pytorch-kinematics and MuJoCo, TCP
Jacobian, IK round trip, input errors, exporter."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import subprocess
import sys
import textwrap
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from xembody.errors import KinematicsError, URDFError
from xembody.robots import get_robot, load_registry
from xembody.robots.config import RobotConfig
from xembody.robots.kinematics import Kinematics, kinematics_for
from xembody.robots.transforms import Transform, angle_between, matrix_to_rpy, rpy_to_matrix
from xembody.sim.mjcf_export import export_serial_urdf

ROBOTS = ("panda", "ur5e", "jaco")  # public URDF, 6-DoF exported, 7-DoF exported


@pytest.fixture(scope="module", params=ROBOTS)
def kin(request: pytest.FixtureRequest) -> Kinematics:
    return kinematics_for(get_robot(request.param))


def _random_q(kin: Kinematics, n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(kin.lower, kin.upper, size=(n, kin.dof))


def _fd_jacobian(kin: Kinematics, q: np.ndarray, eps: float = 1e-5) -> np.ndarray:
    J = np.zeros((q.shape[0], 6, kin.dof))
    for i in range(kin.dof):
        dq = np.zeros(kin.dof)
        dq[i] = eps
        Tp, Tm = kin.fk(q + dq), kin.fk(q - dq)
        J[:, :3, i] = (Tp[:, :3, 3] - Tm[:, :3, 3]) / (2 * eps)
        dR = Tp[:, :3, :3] @ np.swapaxes(Tm[:, :3, :3], 1, 2)  # ~ I + [w]x * 2 eps
        w = np.stack(
            [dR[:, 2, 1] - dR[:, 1, 2], dR[:, 0, 2] - dR[:, 2, 0], dR[:, 1, 0] - dR[:, 0, 1]]
        )
        J[:, 3:, i] = w.T / 2 / (2 * eps)
    return J


def test_fk_shapes_batch_and_dtype(kin: Kinematics) -> None:
    q = _random_q(kin, 16)
    T = kin.fk(q)
    assert T.shape == (16, 4, 4) and T.dtype == np.float64
    assert kin.fk(q[3]).shape == (4, 4)
    np.testing.assert_allclose(kin.fk(q[3]), T[3], atol=1e-12)
    np.testing.assert_allclose(
        kin.fk(q.astype(np.float32)), kin.fk(q.astype(np.float32).astype(np.float64))
    )
    np.testing.assert_array_equal(T[:, 3], np.tile([0.0, 0.0, 0.0, 1.0], (16, 1)))
    R = T[:, :3, :3]
    np.testing.assert_allclose(
        R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-13
    )
    assert kin.fk(np.zeros((0, kin.dof))).shape == (0, 4, 4)


def test_fk_composes_the_config_transforms(kin: Kinematics) -> None:
    """FK = T_canonical_urdfbase @ FK_urdf @ T_ee_tcp: changing T_ee_tcp moves the TCP by it."""
    cfg = kin.config
    offset = Transform((0.01, -0.02, 0.03), (0.0, 0.0, np.sin(0.2), np.cos(0.2)))
    moved = Kinematics(
        dataclasses.replace(
            cfg, T_ee_tcp=Transform.from_matrix(cfg.T_ee_tcp.matrix @ offset.matrix)
        )
    )
    q = _random_q(kin, 8, seed=1)
    np.testing.assert_allclose(moved.fk(q), kin.fk(q) @ offset.matrix, atol=1e-12)
    base = Transform((0.1, 0.2, -0.3), (0.0, np.sin(0.4), 0.0, np.cos(0.4)))
    based = Kinematics(
        dataclasses.replace(
            cfg,
            T_canonical_urdfbase=Transform.from_matrix(
                base.matrix @ cfg.T_canonical_urdfbase.matrix
            ),
        )
    )
    np.testing.assert_allclose(based.fk(q), base.matrix @ kin.fk(q), atol=1e-12)


def test_jacobian_matches_finite_differences(kin: Kinematics) -> None:
    q = _random_q(kin, 10, seed=3)
    J = kin.jacobian(q)
    assert J.shape == (10, 6, kin.dof) and J.dtype == np.float64
    np.testing.assert_allclose(J, _fd_jacobian(kin, q), atol=1e-9)
    assert kin.jacobian(q[0]).shape == (6, kin.dof)


def test_ik_round_trip(kin: Kinematics) -> None:
    q = _random_q(kin, 40, seed=4)
    # keep clear of the limits so that the perturbed start is inside them too
    q = np.clip(q, kin.lower + 0.1, kin.upper - 0.1)
    T = kin.fk(q)
    q0 = q + np.random.default_rng(5).normal(0.0, 0.05, q.shape)
    res = kin.ik(T, q0)
    assert res.q.shape == q.shape and res.converged.shape == (40,)
    assert res.converged.all(), f"not converged: pos {res.pos_err[~res.converged]}"
    T_back = kin.fk(res.q)
    assert np.linalg.norm(T_back[:, :3, 3] - T[:, :3, 3], axis=-1).max() <= 1e-5
    assert angle_between(T_back[:, :3, :3], T[:, :3, :3]).max() <= 1e-4
    np.testing.assert_allclose(
        res.pos_err, np.linalg.norm(T_back[:, :3, 3] - T[:, :3, 3], axis=-1), atol=1e-12
    )
    assert np.all(res.q >= kin.lower) and np.all(res.q <= kin.upper)
    single = kin.ik(T[0], q0[0])
    assert single.q.shape == (kin.dof,) and bool(single.converged)


def test_ik_reports_unreachable_targets() -> None:
    kin = kinematics_for(get_robot("panda"))
    q = _random_q(kin, 3, seed=6)
    T = kin.fk(q)
    T[:, :3, 3] += np.array([5.0, 0.0, 0.0])  # 5 m further out: beyond any reach
    res = kin.ik(T, q, max_iters=30)
    assert not res.converged.any()
    assert np.all(res.pos_err > 3.0)
    assert np.all(res.q >= kin.lower) and np.all(res.q <= kin.upper)


def test_bad_inputs_raise_kinematics_error() -> None:
    kin = kinematics_for(get_robot("panda"))
    with pytest.raises(
        KinematicsError, match=r"q: expected shape \(7,\) or \(T, 7\) .* found shape \(3, 6\)"
    ):
        kin.fk(np.zeros((3, 6)))
    with pytest.raises(KinematicsError, match=r"found shape \(2, 3, 7\)"):
        kin.jacobian(np.zeros((2, 3, 7)))
    q = np.zeros((4, 7))
    q[2, 5] = np.nan
    with pytest.raises(
        KinematicsError, match=r"found NaN/inf at index \(2, 5\) \(shape \(4, 7\)\)"
    ):
        kin.fk(q)
    with pytest.raises(KinematicsError, match=r"expected a numeric array"):
        kin.fk("not joints")  # type: ignore[arg-type]
    with pytest.raises(
        KinematicsError,
        match=r"T_target: expected shape \(4, 4\) or \(T, 4, 4\), found shape \(3, 3\)",
    ):
        kin.ik(np.eye(3), np.zeros(7))
    with pytest.raises(
        KinematicsError,
        match=r"q0: expected shape \(7,\) or \(2, 7\) to match T_target, found shape \(3, 7\)",
    ):
        kin.ik(np.stack([np.eye(4)] * 2), np.zeros((3, 7)))


def test_config_problems_name_the_field(tmp_path: Path) -> None:
    cfg = get_robot("panda")
    swapped = dataclasses.replace(cfg, joint_names=(*cfg.joint_names[:6], "panda_joint9"))
    with pytest.raises(
        KinematicsError,
        match=r"joint_names not in the URDF chain: \['panda_joint9'\]; chain joints not in joint_names: \['panda_joint7'\]",
    ):
        Kinematics(swapped)
    with pytest.raises(
        URDFError, match=r"field 'ee_link': link 'panda_hnd' not found .*did you mean 'panda_hand'"
    ):
        Kinematics(dataclasses.replace(cfg, ee_link="panda_hnd"))
    with pytest.raises(URDFError, match=r"field 'urdf': cannot read URDF"):
        Kinematics(dataclasses.replace(cfg, urdf=str(tmp_path / "missing.urdf")))


def test_kinematics_for_is_cached() -> None:
    cfg = get_robot("ur5e")
    assert kinematics_for(cfg) is kinematics_for(get_robot("ur5e"))
    other = dataclasses.replace(cfg, T_ee_tcp=Transform((0.0, 0.0, 0.1)))
    assert kinematics_for(other) is not kinematics_for(cfg)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3))
def test_rpy_round_trip(rpy: list[float]) -> None:
    R = rpy_to_matrix(np.array(rpy))
    np.testing.assert_allclose(rpy_to_matrix(matrix_to_rpy(R)), R, atol=1e-9)


MJCF = textwrap.dedent(
    """
    <mujoco>
      <compiler angle="radian"/>
      <worldbody>
        <body name="r_base" pos="0.3 -0.2 0.5" quat="0.9 0.1 0.3 0.2">
          <body name="r_l1" pos="0 0 0.2" quat="0.7 0.7 0 0">
            <joint name="r_j1" type="hinge" axis="0 0 1" range="-2 2"/>
            <geom size="0.02"/>
            <body name="r_l2" pos="0.1 0.05 0.3" quat="0.5 0.5 0.5 -0.5">
              <joint name="r_j2" type="hinge" axis="0.6 0 0.8" pos="0.03 -0.04 0.05" ref="0.4"/>
              <geom size="0.02"/>
              <body name="r_mid" pos="0 0.1 0" euler="0.2 0.3 0.1">
                <geom size="0.02"/>
                <body name="r_l3" pos="0 0 0.25">
                  <joint name="r_j3" type="slide" axis="1 1 0" range="-0.1 0.2" ref="0.05"/>
                  <geom size="0.02"/>
                  <body name="r_tip" pos="0.05 0 0.1"><geom size="0.01"/></body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </worldbody>
    </mujoco>
    """
)


def test_exporter_matches_mujoco_with_offsets_refs_and_slides(tmp_path: Path) -> None:
    """Joint positions off the body origin, reference angles, unlimited hinges and slides."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(MJCF)
    data = mujoco.MjData(model)
    ex = export_serial_urdf(model, "r_base", "r_tip", robot_name="toy", strip_prefix="r_")
    assert ex.joint_names == ("j1", "j2", "j3") and ex.mj_joint_names == ("r_j1", "r_j2", "r_j3")
    assert ex.joint_limits[0] == (-2.0, 2.0) and ex.joint_limits[1] is None
    assert 'type="continuous"' in ex.urdf and 'type="prismatic"' in ex.urdf
    assert "l2_joint_frame" in ex.urdf  # r_j2 sits off its body origin
    path = tmp_path / "toy.urdf"
    path.write_text(ex.urdf)
    cfg = RobotConfig(
        name="toy", urdf=str(path), base_link="base", ee_link="tip", joint_names=ex.joint_names,
        joint_limits=((-2.0, 2.0), (-3.0, 3.0), (-0.1, 0.2)),
    )  # fmt: skip
    kin = Kinematics(cfg)
    q = _random_q(kin, 50, seed=7)
    base, tip = model.body("r_base").id, model.body("r_tip").id
    errs_p, errs_r = [], []
    for qi in q:
        data.qpos[:] = qi
        mujoco.mj_kinematics(model, data)
        R_b, p_b = data.xmat[base].reshape(3, 3), data.xpos[base]
        R = R_b.T @ data.xmat[tip].reshape(3, 3)
        p = R_b.T @ (data.xpos[tip] - p_b)
        T = kin.fk(qi)
        errs_p.append(np.linalg.norm(T[:3, 3] - p))
        errs_r.append(angle_between(T[:3, :3], R))
    assert max(errs_p) < 1e-12 and max(errs_r) < 1e-12  # float64 end to end


def test_exporter_errors_name_the_body() -> None:
    import mujoco

    model = mujoco.MjModel.from_xml_string(MJCF)
    with pytest.raises(
        URDFError, match=r"ee_body: no body 'r_tp' in the MuJoCo model.*did you mean 'r_tip'"
    ):
        export_serial_urdf(model, "r_base", "r_tp", robot_name="toy")
    with pytest.raises(
        URDFError, match=r"ee_body: body 'r_l1' is not a descendant of base_body 'r_l2'"
    ):
        export_serial_urdf(model, "r_l2", "r_l1", robot_name="toy")
    ball = mujoco.MjModel.from_xml_string(
        MJCF.replace('type="hinge" axis="0 0 1" range="-2 2"', 'type="ball"')
    )
    with pytest.raises(URDFError, match=r"joint 'r_j1': type mjJNT_BALL has no URDF equivalent"):
        export_serial_urdf(ball, "r_base", "r_tip", robot_name="toy")


# ------------------------------------------------------------------ references: pk and MuJoCo
BUILTIN = tuple(load_registry())


def _pk_chain(cfg: RobotConfig) -> Any:
    """pytorch-kinematics' serial chain of ``cfg`` in float64 (its URDF parse is float32)."""
    import pytorch_kinematics as pk

    with warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
        warnings.simplefilter("ignore")
        full = pk.build_chain_from_urdf(cfg.urdf_path.read_bytes())
    return pk.SerialChain(full, cfg.ee_link, cfg.base_link).to(dtype=torch.float64)


def _mujoco_base_ee(cfg: RobotConfig, q: np.ndarray) -> np.ndarray:
    """``T_base_ee  # (N, 4, 4)`` by MuJoCo's own URDF import (float64) and ``mj_kinematics``."""
    import mujoco

    root = ET.fromstring(cfg.urdf_path.read_bytes())
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    ext = ET.SubElement(root, "mujoco")
    ET.SubElement(
        ext,
        "compiler",
        {
            "fusestatic": "false",
            "discardvisual": "true",
            "boundmass": "1e-3",
            "boundinertia": "1e-6",
        },
    )
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    data = mujoco.MjData(model)
    adr = [model.jnt_qposadr[model.joint(n).id] for n in cfg.joint_names]
    base, ee = model.body(cfg.base_link).id, model.body(cfg.ee_link).id
    out = np.zeros((len(q), 4, 4))
    for i, qi in enumerate(q):
        data.qpos[adr] = qi
        mujoco.mj_kinematics(model, data)
        R_b = data.xmat[base].reshape(3, 3)
        out[i, :3, :3] = R_b.T @ data.xmat[ee].reshape(3, 3)
        out[i, :3, 3] = R_b.T @ (data.xpos[ee] - data.xpos[base])
        out[i, 3, 3] = 1.0
    return out


@pytest.mark.parametrize("name", BUILTIN)
def test_fk_and_jacobian_match_pytorch_kinematics_and_mujoco(name: str) -> None:
    """Every built-in robot: pk agrees to its float32 floor, MuJoCo's URDF import to 1e-12."""
    cfg = get_robot(name)
    kin = kinematics_for(cfg)
    q = _random_q(kin, 200, seed=8)
    T = kin.fk(q)
    chain = _pk_chain(cfg)
    perm = [cfg.joint_names.index(n) for n in chain.get_joint_parameter_names()]
    th = torch.tensor(q[:, perm])
    with torch.no_grad():
        J_pk, T_pk_ee = chain.jacobian(th, ret_eef_pose=True)
    T_pk = kin.T_canonical_urdfbase @ T_pk_ee.numpy() @ kin.T_ee_tcp
    assert np.abs(T[:, :3, 3] - T_pk[:, :3, 3]).max() < 1e-6
    assert angle_between(T[:, :3, :3], T_pk[:, :3, :3]).max() < 1e-6
    # pk's Jacobian is of the ee_link origin in the URDF base frame, columns in chain order
    J = kin.jacobian(q[:20])
    J_ee = np.zeros_like(J)
    J_ee[:, :, perm] = J_pk.numpy()[:20]
    r = (T[:20, :3, 3] - (kin.T_canonical_urdfbase @ T_pk_ee.numpy()[:20])[:, :3, 3])[:, :, None]
    R_cu = kin.T_canonical_urdfbase[:3, :3]
    J_ref_v = R_cu @ J_ee[:, :3] + np.cross(R_cu @ J_ee[:, 3:], r, axis=1)
    np.testing.assert_allclose(J[:, :3], J_ref_v, atol=1e-6)
    np.testing.assert_allclose(J[:, 3:], R_cu @ J_ee[:, 3:], atol=1e-6)
    np.testing.assert_allclose(J[:5], _fd_jacobian(kin, q[:5]), atol=1e-9)
    # MuJoCo compiles the same URDF in float64: agreement far below pk's float32 floor
    T_mj = kin.T_canonical_urdfbase @ _mujoco_base_ee(cfg, q[:50]) @ kin.T_ee_tcp
    assert np.abs(T[:50, :3, 3] - T_mj[:, :3, 3]).max() < 1e-12
    assert angle_between(T[:50, :3, :3], T_mj[:, :3, :3]).max() < 1e-12
    # the decision of docs/kinematics.md: pk's float32 URDF constants put even its float64 FK
    # 1e-8..4e-7 off MuJoCo on every built-in robot (a test reference, never the implementation);
    # should pk ever parse in float64, this fails and the decision is worth revisiting
    assert np.abs(T_pk[:50] - T_mj).max() > 1e-9


URDF_TEMPLATE = """<robot name="toy">
  <link name="base"/><link name="l1"/><link name="tip"/><link name="other"/>
  <joint name="j1" type="{type}">
    <parent link="base"/><child link="l1"/>
    <origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>{extra}
  </joint>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="tip"/><axis xyz="0 1 0"/>
  </joint>
</robot>
"""


def _toy(tmp_path: Path, **fields: str) -> RobotConfig:
    values = {"type": "revolute", "xyz": "0 0 0.1", "axis": "0 0 1", "extra": ""} | fields
    path = tmp_path / "toy.urdf"
    path.write_text(URDF_TEMPLATE.format(**values))
    return RobotConfig(
        name="toy", urdf=str(path), base_link="base", ee_link="tip", joint_names=("j1", "j2"),
        joint_limits=((-1.0, 1.0), (-1.0, 1.0)),
    )  # fmt: skip


def test_prismatic_and_oblique_axes(tmp_path: Path) -> None:
    """A slide along an oblique axis, a hinge about y, no <origin>: closed-form poses."""
    kin = Kinematics(_toy(tmp_path, type="prismatic", axis="0 3 4"))
    T = kin.fk(np.array([[0.5, 0.0], [0.0, np.pi / 2]]))
    np.testing.assert_allclose(T[0, :3, 3], [0.0, 0.3, 0.1 + 0.4], atol=1e-15)
    np.testing.assert_allclose(T[1, :3, :3], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-15)
    J = kin.jacobian(np.array([0.2, 0.3]))
    np.testing.assert_allclose(J[:, 0], [0.0, 0.6, 0.8, 0.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(J[3:, 1], [0.0, 1.0, 0.0], atol=1e-15)


def test_urdf_chain_problems_name_the_joint(tmp_path: Path) -> None:
    with pytest.raises(
        URDFError, match=r"robot 'toy': .*toy.urdf:3: joint 'j1' \(planar, in the arm chain\)"
    ):
        Kinematics(_toy(tmp_path, type="planar"))
    with pytest.raises(
        URDFError, match=r"toy.urdf:5: joint 'j1' <origin>: xyz='0 0' has 2 numbers"
    ):
        Kinematics(_toy(tmp_path, xyz="0 0"))
    with pytest.raises(URDFError, match=r"toy.urdf:5: joint 'j1' <axis>: xyz has zero length"):
        Kinematics(_toy(tmp_path, axis="0 0 0"))
    with pytest.raises(URDFError, match=r"joint 'j1' .*mimics joint 'j2'; mimic joints in the arm"):
        Kinematics(_toy(tmp_path, extra='<mimic joint="j2"/>'))
    cfg = dataclasses.replace(_toy(tmp_path), base_link="other")
    with pytest.raises(
        URDFError,
        match=r"no serial chain from base_link 'other' to ee_link 'tip': .*root link 'base'",
    ):
        Kinematics(cfg)
    (tmp_path / "bad.urdf").write_text("<robot><link name='base'>")
    with pytest.raises(
        URDFError, match=r"field 'urdf': cannot read URDF: .*bad.urdf:1: malformed XML"
    ):
        Kinematics(dataclasses.replace(cfg, urdf=str(tmp_path / "bad.urdf")))


def test_import_does_not_load_torch() -> None:
    code = (
        "import sys, numpy as np; from xembody.robots import get_robot; "
        "from xembody.robots.kinematics import kinematics_for; "
        "kinematics_for(get_robot('panda')).fk(np.zeros(7)); "
        "print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
