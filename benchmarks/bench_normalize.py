"""States + actions from joint trajectories on one core: batched path vs a per-step loop vs MuJoCo.

- xembody: :func:`xembody.normalize.states_and_actions_from_joints` (one batched URDF FK, then the
  vectorized state / SE(3)-delta math) followed by :class:`~xembody.normalize.ActionScaler`.
- per-step loop: the naive way, FK of one configuration at a time plus per-step state and delta
  math in plain numpy (no input checks); its results are checked equal to the batched path's.
- MuJoCo: ``mj_kinematics`` of the same URDF, one configuration at a time from Python (the
  physical reference; FK only, no state or action math). Its TCP positions are also compared with
  xembody's to check that both compute the same kinematics.

A third row times the pose-level half alone (FK excluded), the part this module adds on top of
the kinematics. Everything runs with ``torch.set_num_threads(1)``. Rates are states per second.
"""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np

from benchmarks._table import BenchRow

EPISODES, STEPS = 50, 200  # 10 000 states for the batched path and MuJoCo
LOOP_STATES = 1000  # the per-step loop is slow; its rate is measured on fewer states


def panda() -> Any:
    """The registry's Panda when registered, else example-robot-data's (same kinematics)."""
    from xembody.errors import UnknownEmbodimentError
    from xembody.robots import GripperConfig, RobotConfig, Transform, get_robot

    try:
        return get_robot("panda")
    except UnknownEmbodimentError:
        return RobotConfig(
            name="panda",
            urdf="package:example-robot-data/panda_description/urdf/panda.urdf",
            base_link="panda_link0",
            ee_link="panda_hand",
            joint_names=tuple(f"panda_joint{i}" for i in range(1, 8)),
            joint_limits=(
                (-2.8973, 2.8973),
                (-1.7628, 1.7628),
                (-2.8973, 2.8973),
                (-3.0718, -0.0698),
                (-2.8973, 2.8973),
                (-0.0175, 3.7525),
                (-2.8973, 2.8973),
            ),
            gripper=GripperConfig("parallel", ("panda_finger_joint1",), 0.0, 0.04, (0.0, 0.08)),
            T_ee_tcp=Transform((0.0, 0.0, 0.1034)),
        )


def joint_trajectories(config: Any, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Smooth random joint trajectories ``(E, T, dof)`` within limits, gripper ``(E, T)``."""
    lim = np.array(config.joint_limits)
    mid, half = lim.mean(axis=1), (lim[:, 1] - lim[:, 0]) / 2
    phase = rng.uniform(0, 2 * np.pi, size=(EPISODES, 1, config.dof))
    freq = rng.uniform(0.2, 1.0, size=(EPISODES, 1, config.dof))
    t = np.arange(STEPS)[None, :, None] / 20.0
    q = mid + 0.6 * half * np.sin(freq * t + phase)
    g = 0.02 + 0.02 * np.sin(t[..., 0] + phase[..., 0, :1])
    return q, g


def interleaved_best(fns: dict[str, Any], repeats: int) -> dict[str, float]:
    """Best time of each function, timed in turns: load from other processes hits all alike."""
    best = dict.fromkeys(fns, float("inf"))
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - start)
    return best


def mujoco_model(config: Any) -> tuple[Any, Any, int]:
    """MuJoCo model of the URDF's kinematics (meshes dropped, fixed links kept as bodies)."""
    import mujoco

    root = ET.fromstring(config.urdf_path.read_bytes())
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    ext = ET.SubElement(root, "mujoco")
    ET.SubElement(ext, "compiler", {"fusestatic": "false", "discardvisual": "true"})
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    data = mujoco.MjData(model)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, config.ee_link)
    return model, data, body


def run() -> list[BenchRow]:
    import mujoco
    import torch

    from xembody.normalize import (
        ActionScaler,
        states_and_actions_from_joints,
        states_and_actions_from_poses,
        tcp_poses,
    )
    from xembody.normalize.gripper import OPENING_SCALE_M, qpos_to_opening, qpos_to_width
    from xembody.normalize.rotations import hemisphere_quat_xyzw, matrix_to_quat_xyzw, matrix_to_rpy
    from xembody.robots.kinematics import kinematics_for

    torch.set_num_threads(1)
    config = panda()
    kin = kinematics_for(config)
    q, g = joint_trajectories(config, np.random.default_rng(0))
    n_states = q.shape[0] * q.shape[1]
    scaler = ActionScaler()

    def batched() -> tuple[np.ndarray, np.ndarray]:
        state, action = states_and_actions_from_joints(config, q, g[..., None])
        return state, scaler.scale(action).scaled

    state_b, action_b = batched()

    q_loop, g_loop = q.reshape(-1, config.dof)[:LOOP_STATES], g.reshape(-1)[:LOOP_STATES]

    grip = config.gripper
    (w_lo, w_hi), bounds = grip.width_range, scaler.bounds

    def step_math(prev: np.ndarray | None, T: np.ndarray, gq: float) -> tuple[Any, Any]:
        """One step of state and action math, plain numpy, no input checks (the naive way)."""
        frac = (gq - grip.qpos_closed) / (grip.qpos_open - grip.qpos_closed)
        w = min(max(w_lo + frac * (w_hi - w_lo), w_lo), w_hi)
        quat = hemisphere_quat_xyzw(matrix_to_quat_xyzw(T[:3, :3]))
        state = np.concatenate([T[:3, 3], quat, [w]]).astype(np.float32)
        if prev is None:
            return state, None
        rpy = matrix_to_rpy(T[:3, :3] @ prev[:3, :3].T)
        opening = min(max(w / OPENING_SCALE_M, 0.0), 1.0)  # one physical scale (conventions)
        raw = np.concatenate([T[:3, 3] - prev[:3, 3], rpy, [opening]])
        scaled = np.clip(raw / bounds, -1.0, 1.0)
        scaled[6] = min(max(raw[6], 0.0), 1.0)
        return state, scaled

    def loop() -> tuple[np.ndarray, np.ndarray]:
        states, actions, prev = [], [], None
        for t in range(LOOP_STATES):
            T = kin.fk(q_loop[t])  # (4, 4): FK of one configuration
            state, action = step_math(prev, T, float(g_loop[t]))
            states.append(state)
            if action is not None:
                actions.append(action)
            prev = T
        return np.stack(states), np.stack(actions)

    state_l, action_l = loop()
    # same numbers as the batched path (first episode; actions inside one episode only)
    np.testing.assert_allclose(state_l[:STEPS], state_b[0], atol=1e-6)
    np.testing.assert_allclose(action_l[: STEPS - 1], action_b[0], atol=1e-6)

    model, data, body = mujoco_model(config)
    qflat = q.reshape(-1, config.dof)
    adr = np.array(
        [
            model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)]
            for n in config.joint_names
        ]
    )
    pos = np.empty((n_states, 3))

    def mj() -> None:
        for i in range(n_states):
            data.qpos[adr] = qflat[i]
            mujoco.mj_kinematics(model, data)
            pos[i] = data.xpos[body]

    mj()  # fills pos for the comparison below
    # physical reference: MuJoCo's ee body frame + the fixed TCP offset == xembody's TCP
    xmat = np.empty((n_states, 3, 3))
    for i in range(0, n_states, max(1, n_states // 200)):
        data.qpos[adr] = qflat[i]
        mujoco.mj_kinematics(model, data)
        xmat[i] = data.xmat[body].reshape(3, 3)
    sample = np.arange(0, n_states, max(1, n_states // 200))
    T_tcp = config.T_canonical_urdfbase.matrix
    tcp_mj = (
        T_tcp[:3, :3] @ (pos[sample] + xmat[sample] @ config.T_ee_tcp.matrix[:3, 3])[..., None]
    )[..., 0] + T_tcp[:3, 3]
    tcp_ours = tcp_poses(config, q).reshape(-1, 4, 4)[sample, :3, 3]
    fk_gap = float(np.abs(tcp_mj - tcp_ours).max())
    if fk_gap > 1e-5:
        raise RuntimeError(f"MuJoCo and xembody TCP positions differ by {fk_gap:.3g} m")

    # the pose-level half alone (FK excluded): what xembody.normalize adds on top of kinematics
    T_all = tcp_poses(config, q)  # (E, T, 4, 4)
    w_all = qpos_to_width(config.gripper, g[..., None])
    o_all = qpos_to_opening(config.gripper, g[..., None])[..., 1:]

    def pose_math() -> None:
        _, action = states_and_actions_from_poses(T_all, w_all, o_all)
        scaler.scale(action)

    T_flat, g_flat = T_all.reshape(-1, 4, 4), g.reshape(-1)

    def pose_loop() -> None:
        prev = None
        for t in range(LOOP_STATES):
            step_math(prev, T_flat[t], float(g_flat[t]))
            prev = T_flat[t]

    best = interleaved_best({"batched": batched, "mujoco": mj, "pose": pose_math}, 7)
    t_batched, t_mj, t_pose = best["batched"], best["mujoco"], best["pose"]
    slow = interleaved_best({"loop": loop, "pose_loop": pose_loop}, 2)
    t_loop, t_pose_loop = slow["loop"], slow["pose_loop"]

    rate_b = n_states / t_batched
    return [
        BenchRow(
            f"states+actions from joints, {config.name}, {n_states} states, 1 core",
            rate_b,
            LOOP_STATES / t_loop,
            "per-step loop: FK one config + per-step math",
            "states/s",
        ),
        BenchRow(
            f"same vs MuJoCo FK (TCP agrees to {fk_gap:.1e} m)",
            rate_b,
            n_states / t_mj,
            "MuJoCo mj_kinematics, Python loop, FK only",
            "states/s",
        ),
        BenchRow(
            "pose-level state+action math only (FK excluded)",
            n_states / t_pose,
            LOOP_STATES / t_pose_loop,
            "same math one step at a time",
            "states/s",
        ),
    ]


if __name__ == "__main__":
    from benchmarks._table import format_table

    print(format_table(run()))
