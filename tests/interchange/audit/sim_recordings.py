"""Short scripted robosuite episodes of several arms: the clean data the audit corpus is made of.

Each arm runs the ``Lift`` scene driven by a fixed script of common actions (not the expert): the
TCP translates and turns about all three axes at once (sinusoids of different periods, so Euler
orders and frames differ measurably), and the gripper closes and opens again. The clean
representation of an episode is what ``xembody build`` stores: the 8-D state by URDF forward
kinematics of the recorded joints and the commanded opening (:func:`clean_episode`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xembody.normalize.conventions import CommonEpisode

ARMS: tuple[str, ...] = ("panda", "ur5e", "kinova3")


@dataclass(frozen=True, eq=False)
class SimEpisode:
    """One recorded episode: ``joints  # (T, dof)``, ``gripper_qpos  # (T, G)``, the commanded
    opening ``command  # (T,)`` and ``timestamps  # (T,)``."""

    robot: str
    joints: np.ndarray
    gripper_qpos: np.ndarray
    command: np.ndarray
    timestamps: np.ndarray


def script(steps: int, seed: int, motion: str = "wiggle") -> np.ndarray:
    """The scaled common actions ``(steps, 7)`` of one episode (module docstring); ``motion``
    ``yaw`` turns about the vertical only."""
    t = np.arange(steps, dtype=np.float64)
    phase = np.random.default_rng(seed).uniform(0, 2 * np.pi, 6)
    periods = np.array([17.0, 23.0, 29.0, 13.0, 19.0, 11.0])
    amplitude = np.array([0.25, 0.25, 0.2, 0.12, 0.12, 0.16])
    action = np.zeros((steps, 7))
    action[:, :6] = amplitude * np.sin(2 * np.pi * t[:, None] / periods + phase)
    if motion == "yaw":
        action[:, 3:5] = 0.0
    closed = (t >= steps * 0.3) & (t < steps * 0.65)
    action[:, 6] = np.where(closed, 0.0, 1.0)
    return action


def record(
    robot: str, episodes: int, steps: int, seed: int = 0, motion: str = "wiggle"
) -> list[SimEpisode]:
    """``episodes`` scripted episodes of ``robot`` (one environment, seeds ``seed + i``)."""
    from xembody.envs import make

    env = make("Lift", robot, obs_mode="lowdim")
    inner = env.unwrapped
    hz = float(inner.robot.config.control_hz)
    out = []
    try:
        for i in range(episodes):
            env.reset(seed=seed + i)
            actions = script(steps, seed + i, motion)
            q, grip = [], []
            for t in range(steps):
                q.append(inner.joint_state())
                grip.append(inner.gripper_qpos())
                env.step(actions[t].astype(np.float32))
            times = np.arange(steps) / hz
            out.append(SimEpisode(robot, np.stack(q), np.stack(grip), actions[:, 6].copy(), times))
    finally:
        env.close()
    return out


def clean_episode(config: object, episode: SimEpisode) -> CommonEpisode:
    """The episode in the common representation (canonical TCP poses by FK, finger gap)."""
    from xembody.normalize.state import gripper_widths, tcp_poses

    poses = tcp_poses(config, episode.joints)  # type: ignore[arg-type]
    width = gripper_widths(config, episode.gripper_qpos, (len(poses),))  # type: ignore[arg-type]
    return CommonEpisode(poses, width, episode.command, episode.joints, episode.timestamps)


#: Episodes and steps per arm of the corpus (tiny: the corpus is about conventions, not skill).
EPISODES, STEPS = 3, 40


def cached_recordings(folder: Path) -> dict[str, list[SimEpisode]]:
    """Every arm's episodes (and ``panda-yaw``), read from ``$XEMBODY_AUDIT_SIM_CACHE`` when it
    holds them (else recorded, and stored there when set)."""
    import os

    cache = os.environ.get("XEMBODY_AUDIT_SIM_CACHE")
    root = Path(cache) if cache else folder
    out: dict[str, list[SimEpisode]] = {}
    plan = [(arm, arm, "wiggle", EPISODES) for arm in ARMS] + [("panda-yaw", "panda", "yaw", 2)]
    for key, robot, motion, n in plan:
        path = root / f"{key}-{n}x{STEPS}.npz"
        if path.is_file():
            with np.load(path) as z:
                out[key] = [
                    SimEpisode(robot, z[f"q{i}"], z[f"g{i}"], z[f"c{i}"], z[f"t{i}"])
                    for i in range(n)
                ]
            continue
        episodes = record(robot, n, STEPS, motion=motion)
        out[key] = episodes
        root.mkdir(parents=True, exist_ok=True)
        arrays = {}
        for i, e in enumerate(episodes):
            arrays.update({f"q{i}": e.joints, f"g{i}": e.gripper_qpos, f"c{i}": e.command,
                           f"t{i}": e.timestamps})  # fmt: skip
        np.savez(path, **arrays)
    return out


__all__ = [
    "ARMS",
    "EPISODES",
    "STEPS",
    "SimEpisode",
    "cached_recordings",
    "clean_episode",
    "record",
    "script",
]
