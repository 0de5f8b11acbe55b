"""Small kinematic episodes for the audit's fast tests: smooth joint motion of a registered robot
through its URDF forward kinematics (no simulator), with the gripper closing and opening."""

from __future__ import annotations

import numpy as np

from xembody.normalize.conventions import CommonEpisode

#: panda's joints near its usual working pose (gripper down, in front of the base)
PANDA_HOME = np.array([0.0, 0.2, 0.0, -2.2, 0.0, 2.4, 0.785])


def joint_episodes(
    n: int = 6, steps: int = 40, seed: int = 0, single_axis: bool = False
) -> list[tuple[CommonEpisode, np.ndarray]]:
    """``n`` panda episodes ``(CommonEpisode, gripper_qpos (T, 2))``. ``single_axis``: only the
    three parallel pitch joints (2, 4, 6) move, so the TCP turns about one axis only."""
    from xembody.normalize.state import gripper_widths, tcp_poses
    from xembody.robots.registry import load_registry

    config = load_registry()["panda"]
    rng = np.random.default_rng(seed)
    t = np.arange(steps)
    out = []
    for _ in range(n):
        phase = rng.uniform(0, 2 * np.pi, 7)
        amp = np.array([0.25, 0.2, 0.25, 0.2, 0.3, 0.25, 0.4])
        if single_axis:
            amp[[0, 2, 4, 6]] = 0.0
        q = PANDA_HOME + amp * np.sin(2 * np.pi * t[:, None] / (steps * 0.8) + phase)
        command = np.where((t >= steps * 0.3) & (t < steps * 0.65), 0.0, 1.0)
        finger = np.empty(steps)
        finger[0] = 0.0399
        for i in range(1, steps):  # the fingers move toward the command at a fixed speed
            target = 0.0399 if command[i - 1] > 0.5 else 0.0005
            finger[i] = finger[i - 1] + np.clip(target - finger[i - 1], -0.006, 0.006)
        grip = np.stack([finger, finger], axis=1)
        poses = tcp_poses(config, q)
        width = gripper_widths(config, grip, (steps,))
        times = t / 20.0
        out.append((CommonEpisode(poses, width, command, q, times), grip))
    return out


__all__ = ["PANDA_HOME", "joint_episodes"]
