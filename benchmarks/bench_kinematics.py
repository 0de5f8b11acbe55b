"""URDF kinematics on one core: xembody's float64 numpy FK / Jacobian vs pytorch-kinematics.

The benchmark behind the decision in docs/kinematics.md (pytorch-kinematics is a test and
benchmark reference only). Both sides compute the same TCP quantities of the same URDF for the
same joint configurations, ``torch.set_num_threads(1)``:

- FK of a batch: :meth:`xembody.robots.kinematics.Kinematics.fk` vs pytorch-kinematics'
  ``SerialChain.forward_kinematics`` in float64 (its URDF numbers are parsed in float32);
- FK of one configuration (per-call latency, what an env step or an IK seed costs);
- the TCP Jacobian: ``Kinematics.jacobian`` vs ``SerialChain.jacobian``;
- gradients of the TCP position: xembody's analytic Jacobian vs pytorch-kinematics' FK forward
  and autograd backward (what a differentiable torch FK would be used for).

The precision of each side against MuJoCo's own float64 import of the URDF is printed in the
first row's figure. Rates are joint configurations per second.
"""

from __future__ import annotations

import contextlib
import io
import warnings
from typing import Any

import numpy as np

from benchmarks._table import BenchRow
from benchmarks.bench_normalize import interleaved_best, mujoco_model, panda

N = 10_000
N_PRECISION = 200


def _pk_chain(config: Any) -> Any:
    import pytorch_kinematics as pk
    import torch

    with warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
        warnings.simplefilter("ignore")
        full = pk.build_chain_from_urdf(config.urdf_path.read_bytes())
    return pk.SerialChain(full, config.ee_link, config.base_link).to(dtype=torch.float64)


def _mujoco_tcp(config: Any, q: np.ndarray) -> np.ndarray:
    """``T_canonical_tcp  # (N, 4, 4)`` by MuJoCo's URDF import and ``mj_kinematics``."""
    import mujoco

    model, data, body = mujoco_model(config)
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, config.base_link)
    adr = [model.jnt_qposadr[model.joint(n).id] for n in config.joint_names]
    out = np.tile(np.eye(4), (len(q), 1, 1))
    for i, qi in enumerate(q):
        data.qpos[adr] = qi
        mujoco.mj_kinematics(model, data)
        R_b = data.xmat[base].reshape(3, 3)
        out[i, :3, :3] = R_b.T @ data.xmat[body].reshape(3, 3)
        out[i, :3, 3] = R_b.T @ (data.xpos[body] - data.xpos[base])
    return config.T_canonical_urdfbase.matrix @ out @ config.T_ee_tcp.matrix


def run() -> list[BenchRow]:
    import torch

    from xembody.robots.kinematics import kinematics_for

    torch.set_num_threads(1)
    config = panda()
    kin = kinematics_for(config)
    chain = _pk_chain(config)
    perm = [config.joint_names.index(n) for n in chain.get_joint_parameter_names()]
    q = np.random.default_rng(0).uniform(kin.lower, kin.upper, size=(N, kin.dof))
    th = torch.tensor(q[:, perm])
    th1 = th[:1].clone()
    Tb, Te = kin.T_canonical_urdfbase, kin.T_ee_tcp

    def pk_fk(t: Any) -> np.ndarray:
        with torch.no_grad():
            return np.asarray(Tb @ chain.forward_kinematics(t).get_matrix().numpy() @ Te)

    # precision against MuJoCo's float64 import of the same URDF
    T_mj = _mujoco_tcp(config, q[:N_PRECISION])
    err_ours = float(np.abs(kin.fk(q[:N_PRECISION]) - T_mj).max())
    err_pk = float(np.abs(pk_fk(th[:N_PRECISION]) - T_mj).max())

    th_grad = th.clone().requires_grad_(True)

    def pk_grad() -> None:
        chain.forward_kinematics(th_grad).get_matrix()[:, :3, 3].sum().backward()

    def pk_jacobian() -> None:
        with torch.no_grad():
            chain.jacobian(th)

    best = interleaved_best(
        {
            "fk": lambda: kin.fk(q),
            "pk_fk": lambda: pk_fk(th),
            "jac": lambda: kin.jacobian(q),
            "pk_jac": pk_jacobian,
            "pk_grad": pk_grad,
        },
        5,
    )
    single = interleaved_best({"fk1": lambda: kin.fk(q[0]), "pk_fk1": lambda: pk_fk(th1)}, 200)
    return [
        BenchRow(
            f"URDF FK float64, {config.name}, {N} configs, 1 core (max |T - MuJoCo|: "
            f"xembody {err_ours:.1e}, pk {err_pk:.1e})",
            N / best["fk"],
            N / best["pk_fk"],
            "pytorch-kinematics forward_kinematics, float64 CPU",
            "configs/s",
        ),
        BenchRow(
            "URDF FK, one configuration per call",
            1 / single["fk1"],
            1 / single["pk_fk1"],
            "pytorch-kinematics, one configuration",
            "calls/s",
        ),
        BenchRow(
            f"TCP Jacobian, {N} configs",
            N / best["jac"],
            N / best["pk_jac"],
            "pytorch-kinematics SerialChain.jacobian",
            "configs/s",
        ),
        BenchRow(
            "d(TCP position)/dq: analytic Jacobian",
            N / best["jac"],
            N / best["pk_grad"],
            "pytorch-kinematics FK + autograd backward",
            "configs/s",
        ),
    ]


if __name__ == "__main__":
    from benchmarks._table import format_table

    print(format_table(run()))
