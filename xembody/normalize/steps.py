"""One episode's joints -> its stored steps: the 8-D state and the 7-D action of every step.

For an episode of ``T`` steps (docs/conventions.md, "8-D state" and "7-D common action"):

- ``state[t]`` from the URDF FK of ``q[t]`` and the finger gap of ``gripper_qpos[t]``;
- for ``t < T - 1``: ``raw[t] = [p_{t+1} - p_t, rot(R_{t+1} R_t^T), g_t]`` with ``g_t`` the
  commanded opening;
- the last step has no next pose: ``raw[T-1] = [0, 0, 0, 0, 0, 0, g_{T-1}]`` (zero motion, the
  last gripper target);
- ``action = ActionScaler(rotation).scale(raw)`` (0.05 m, 0.5 rad per unit, clipped to [-1, 1]).

The dataset builder (:mod:`xembody.rlds.convert`) and ingest (:mod:`xembody.interchange.convert`)
both store steps through :func:`steps_from_joints`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from xembody.normalize.actions import states_and_actions_from_poses
from xembody.normalize.scaling import ActionScaler, ScaleResult
from xembody.normalize.state import gripper_widths, tcp_poses
from xembody.robots.config import RobotConfig


@dataclass(frozen=True, eq=False)
class EpisodeSteps:
    """``state  # (T, 8) float32``, ``raw  # (T, 7) float64`` (unscaled, last step padded) and
    ``scaled`` (the stored action ``scaled.scaled  # (T, 7)`` with its clip/outlier counts)."""

    state: np.ndarray
    raw: np.ndarray
    scaled: ScaleResult


def steps_from_joints(
    config: RobotConfig,
    q: np.ndarray,
    gripper_qpos: np.ndarray,
    gripper_open: np.ndarray,
    rotation: str = "rpy",
) -> EpisodeSteps:
    """The stored steps of one episode (module docstring), with one forward-kinematics pass.

    ``q  # (T, dof)`` in ``config.joint_names`` order; ``gripper_qpos  # (T, G)`` native gripper
    joints (``G = 0``: no gripper joints); ``gripper_open  # (T,)`` the commanded opening of
    every step in [0, 1].
    """
    steps = int(np.shape(q)[0])
    grip = np.asarray(gripper_qpos)
    if grip.ndim == 2 and grip.shape[1] == 0:
        grip = np.zeros((steps,))
    g_cmd = np.asarray(gripper_open, dtype=np.float64)
    T_base_tcp = tcp_poses(config, q)  # (T, 4, 4)
    # quaternion sign q . q_ref >= 0: the state's hemisphere rule
    state, moves = states_and_actions_from_poses(
        T_base_tcp, gripper_widths(config, grip, (steps,)), g_cmd, rotation
    )
    raw = np.zeros((steps, 7), dtype=np.float64)
    raw[:-1] = moves
    raw[-1, 6] = g_cmd[-1]
    return EpisodeSteps(state, raw, ActionScaler(rotation=rotation).scale(raw))


__all__ = ["EpisodeSteps", "steps_from_joints"]
