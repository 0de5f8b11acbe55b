"""One episode's joints -> its stored steps: the 8-D state and the 7-D action of every step.

For an episode of ``T`` steps (docs/conventions.md, "8-D state" and "7-D common action"):

- ``state[t]`` from the URDF FK of ``q[t]`` and the finger gap of ``gripper_qpos[t]``;
- ``raw[t] = [p_{t+1} - p_t, rot(R_{t+1} R_t^T), g_t]`` with ``g_t`` the commanded opening, where
  pose ``T`` is the one the last action reached (``final_q``, the recording's ``final/``): every
  step's action is the motion executed from its observation;
- without ``final_q`` the last row's motion is zero: only a native recording's filled
  ``common_action`` is made so (an ingested source, :mod:`xembody.interchange.convert`); a
  dataset stores the steps of :func:`xembody.collect.recording.executed_episode`, which always
  have a final pose;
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
    """``state  # (T, 8) float32``, ``raw  # (T, 7) float64`` (unscaled), ``scaled`` (the stored
    action ``scaled.scaled  # (T, 7)`` with its clip/outlier counts) and ``final_state  # (8,)
    float32``, the state the last action reached (None without ``final_q``)."""

    state: np.ndarray
    raw: np.ndarray
    scaled: ScaleResult
    final_state: np.ndarray | None = None


def steps_from_joints(
    config: RobotConfig,
    q: np.ndarray,
    gripper_qpos: np.ndarray,
    gripper_open: np.ndarray,
    rotation: str = "rpy",
    *,
    final_q: np.ndarray | None = None,
    final_gripper_qpos: np.ndarray | None = None,
) -> EpisodeSteps:
    """The stored steps of one episode (module docstring), with one forward-kinematics pass.

    ``q  # (T, dof)`` in ``config.joint_names`` order; ``gripper_qpos  # (T, G)`` native gripper
    joints (``G = 0``: no gripper joints); ``gripper_open  # (T,)`` the commanded opening of
    every step in [0, 1]; ``final_q  # (dof,)`` and ``final_gripper_qpos  # (G,)``: the pose the
    last action reached.
    """
    steps = int(np.shape(q)[0])
    has_final = final_q is not None
    if final_q is not None:
        q = np.concatenate([np.asarray(q, dtype=np.float64), np.reshape(final_q, (1, -1))])
        grip_rows = np.reshape(
            np.asarray(final_gripper_qpos if final_gripper_qpos is not None else ()), (1, -1)
        )
        gripper_qpos = np.concatenate([np.asarray(gripper_qpos, dtype=np.float64), grip_rows])
    rows = steps + int(has_final)
    grip = np.asarray(gripper_qpos)
    if grip.ndim == 2 and grip.shape[1] == 0:
        grip = np.zeros((rows,))
    g_cmd = np.asarray(gripper_open, dtype=np.float64)
    g_rows = np.concatenate([g_cmd, g_cmd[-1:]]) if has_final else g_cmd
    T_base_tcp = tcp_poses(config, q)  # (rows, 4, 4)
    # quaternion sign q . q_ref >= 0: the state's hemisphere rule
    state, moves = states_and_actions_from_poses(
        T_base_tcp, gripper_widths(config, grip, (rows,)), g_rows, rotation
    )
    raw = np.zeros((steps, 7), dtype=np.float64)
    raw[: moves.shape[0]] = moves[:steps]
    raw[-1, 6] = g_cmd[-1]
    final_state = state[steps] if has_final else None
    return EpisodeSteps(state[:steps], raw, ActionScaler(rotation=rotation).scale(raw), final_state)


__all__ = ["EpisodeSteps", "steps_from_joints"]
