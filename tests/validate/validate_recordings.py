"""Native recordings of one shared pick task on several robots, for the validator's tests.

Unlike :mod:`xembody.rlds.synthetic` (random joint waves, different per robot), every robot here
does the *same* task in its canonical base frame: start above the table, move to a cube placed
forward-left of the start (so ``dy`` is mostly positive), descend, close the gripper (the fingers
follow with a lag and stop at the cube), lift. Joint trajectories come from the robot's own URDF
inverse kinematics, so the data is what a well-calibrated multi-robot collection looks like: the
cross-embodiment checks must pass on it, and fail when one thing is corrupted.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from xembody.collect.recording import Episode, EpisodeMeta, RecordingWriter, recording_path
from xembody.normalize.gripper import opening_to_qpos, width_to_opening
from xembody.robots.config import RobotConfig
from xembody.robots.kinematics import kinematics_for

TASK = "pick"
ROBOTS = ("panda", "ur5e")
NAME = "xdemo/all"
INSTRUCTION = "pick up the red cube"
#: robosuite's home joint positions (a top-down grasp posture), used as IK seeds.
HOME = {
    "panda": (0.0, np.pi / 16, 0.0, -np.pi / 2 - np.pi / 3, 0.0, np.pi - 0.2, np.pi / 4),
    "ur5e": (-0.47, -1.735, 2.480, -2.275, -1.590, -1.991),
}
CUBE_WIDTH = 0.04  # m
#: The grasp is tilted 0.15 rad from straight down: exactly top-down has qw = 0, where the
#: qw >= 0 convention flips the quaternion's sign between steps (``numbers.quaternion`` warns).
TILT = 0.15


def _rot_z(yaw: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros((*np.shape(yaw), 3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def _smooth(n: int) -> np.ndarray:
    """``n`` values rising smoothly from just above 0 to 1 (smoothstep)."""
    u = np.arange(1, n + 1) / n
    return u * u * (3 - 2 * u)


def task_poses(rng: np.random.Generator, steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(T_tcp  # (T, 4, 4), opening_cmd  # (T,), cube  # (T, 3))`` of one pick episode."""
    start = np.array([0.44, -0.08, 0.10]) + rng.uniform(-0.02, 0.02, 3)
    cube = np.array([0.56, 0.07, -0.09]) + np.r_[rng.uniform(-0.03, 0.03, 2), 0.0]
    above = cube + np.array([0.0, 0.0, 0.08])
    lift = cube + np.array([0.0, 0.0, 0.16])
    yaw_end = rng.uniform(-0.4, 0.4)
    n_app, n_down, n_close = int(0.4 * steps), int(0.2 * steps), max(2, int(0.1 * steps))
    n_lift = steps - 1 - n_app - n_down - n_close
    s_app, s_down, s_lift = _smooth(n_app), _smooth(n_down), _smooth(n_lift)
    path = [start[None]]
    path.append(start + s_app[:, None] * (above - start))
    path.append(above + s_down[:, None] * (cube - above))
    path.append(np.repeat(cube[None], n_close, axis=0))
    path.append(cube + s_lift[:, None] * (lift - cube))
    p = np.concatenate(path)  # (T, 3)
    yaw = np.concatenate([[0.0], yaw_end * s_app, np.full(steps - 1 - n_app, yaw_end)])
    tilt = np.pi - TILT  # about x: top-down less TILT, so that qw stays away from 0
    Rx = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    R = _rot_z(yaw) @ Rx
    T = np.tile(np.eye(4), (steps, 1, 1))
    T[:, :3, :3], T[:, :3, 3] = R, p
    close_at = 1 + n_app + n_down
    opening = np.where(np.arange(steps) < close_at, 1.0, 0.0)
    cube_path = np.repeat(cube[None], steps, axis=0)
    cube_path[close_at + n_close :] = p[close_at + n_close :]  # carried by the gripper
    return T, opening, cube_path


def solve_joints(config: RobotConfig, T: np.ndarray) -> np.ndarray:
    """``q  # (E, T, dof)`` for TCP targets ``T  # (E, T, 4, 4)``, each step seeded by the last."""
    kin = kinematics_for(config)
    E, steps = T.shape[:2]
    lo, hi = np.asarray(config.joint_limits).T
    home = np.asarray(HOME.get(config.name, (lo + hi) / 2), dtype=np.float64)
    q = np.zeros((E, steps, config.dof))
    seed = np.repeat(home[None], E, axis=0)
    for t in range(steps):
        res = kin.ik(T[:, t], seed, max_iters=200)
        if not np.all(res.converged):
            raise RuntimeError(
                f"{config.name}: IK did not converge at step {t} (pos err {res.pos_err.max():.2g})"
            )
        q[:, t] = res.q
        seed = res.q
    if np.abs(np.diff(q, axis=1)).max() > 0.5:
        raise RuntimeError(f"{config.name}: IK jumped between branches")
    return q


def task_episodes(
    config: RobotConfig, *, session: int, episodes: int, steps: int, seed: int = 0,
    image_size: int = 16,
) -> list[Episode]:  # fmt: skip
    """``episodes`` pick episodes of ``steps`` steps for ``config`` (deterministic in the seeds)."""
    rng = np.random.default_rng([seed, session, len(config.name)])
    plans = [task_poses(rng, steps) for _ in range(episodes)]
    q_all = solve_joints(config, np.stack([p[0] for p in plans]))
    g = config.gripper
    hi = g.width_range[1]
    floor = width_to_opening(g, np.array(min(CUBE_WIDTH, hi)))
    dt = 1.0 / config.control_hz
    out = []
    for k, ((_T, opening_cmd, cube), q) in enumerate(zip(plans, q_all, strict=True)):
        reached = np.empty(steps)
        reached[0] = opening_cmd[0]
        for t in range(1, steps):  # first-order lag; the cube blocks the fingers
            reached[t] = reached[t - 1] + 0.5 * (opening_cmd[t - 1] - reached[t - 1])
            reached[t] = max(reached[t], float(floor)) if opening_cmd[t - 1] < 0.5 else reached[t]
        gq = np.repeat(opening_to_qpos(g, reached)[:, None], len(g.joint_names), axis=1)
        qd = np.gradient(q, dt, axis=0)
        success = k != 1  # episode 1 of every session runs out of time
        yy, xx = np.mgrid[0:image_size, 0:image_size]
        base = xx[None] * 7 + yy[None] * 3 + np.arange(steps)[:, None, None] * 5
        frames = (np.stack([base, base * 2 + 17, 255 - base], axis=-1) % 256).astype(np.uint8)
        meta = EpisodeMeta(
            robot=config.name, task=TASK, session=session, episode_id=k,
            joint_names=config.joint_names, control_hz=config.control_hz,
            instruction=INSTRUCTION, seed=seed, success=success, terminated=success,
            expert="validate_recordings",
        )  # fmt: skip
        common = np.zeros((steps, 7))
        common[:, 6] = opening_cmd
        out.append(
            Episode(
                meta=meta,
                joint_positions=q,
                joint_velocities=qd,
                gripper_qpos=gq,
                raw_action=np.concatenate([qd, (1 - 2 * opening_cmd)[:, None]], axis=1),
                common_action=common,
                timestamps=np.arange(steps) * dt,
                reward=np.where(np.arange(steps) == steps - 1, float(success), 0.0),
                object_state=np.concatenate([cube, np.tile([0, 0, 0, 1.0], (steps, 1))], axis=1),
                images={"agentview": frames, "robot0_eye_in_hand": frames[:, ::-1].copy()},
            )
        )
    return out


def write_task_recordings(
    raw_dir: str | Path,
    configs: Sequence[RobotConfig],
    *,
    sessions: int = 2,
    episodes: int = 2,
    steps: int = 30,
    seed: int = 0,
    image_size: int = 16,
) -> list[Path]:
    """One file per (robot, session) under ``raw_dir``; return the paths."""
    paths = []
    for config in configs:
        for session in range(sessions):
            path = recording_path(raw_dir, config.name, TASK, session)
            with RecordingWriter(
                path, robot=config.name, task=TASK, session=session, overwrite=True
            ) as writer:
                for episode in task_episodes(
                    config, session=session, episodes=episodes, steps=steps, seed=seed,
                    image_size=image_size,
                ):  # fmt: skip
                    writer.append(episode)
            paths.append(path)
    return paths


def copy_with_joint_beyond_limit(raw: Path, out: Path) -> Path:
    """A copy of ``raw`` at ``out`` whose panda session 0 has joint 7 0.1 rad past its upper limit
    at steps 12-15 (FK consistent: the recording is rewritten from the joints)."""
    import dataclasses
    import shutil

    from xembody.robots.registry import load_registry

    config = load_registry()["panda"]
    shutil.copytree(raw, out)
    episodes = task_episodes(config, session=0, episodes=2, steps=30)
    q = episodes[0].joint_positions.copy()
    q[12:16, 6] = config.joint_limits[6][1] + 0.1
    episodes[0] = dataclasses.replace(episodes[0], joint_positions=q)
    with RecordingWriter(
        recording_path(out, "panda", TASK, 0), robot="panda", task=TASK, session=0,
        overwrite=True,
    ) as writer:  # fmt: skip
        for ep in episodes:
            writer.append(ep)
    return out


def build_all(raw: Path, data_dir: Path) -> Path:
    """``xdemo/all`` of ``raw`` built into ``data_dir`` by the real builder (16 px images)."""
    from xembody.rlds import plan
    from xembody.rlds.build import build

    plan._CACHE.clear()  # patched conversions must not be served from the per-process cache
    build(raw, data_dir=data_dir, configs=["all"], image_size=16)
    plan._CACHE.clear()
    return data_dir
