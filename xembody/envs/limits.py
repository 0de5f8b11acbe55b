"""Can a simulated arm do a task's grasps? Self-collision and payload at the grasp poses.

:mod:`xembody.envs.reach` checks, on the URDF alone, that the TCP reaches the corners of a task's
grasp region with the gripper down. This module checks, on the simulated arm (an
:class:`~xembody.envs.env.XEmbodyEnv`), what the URDF cannot tell:

- **self-collision**: at each corner (gripper yaw 0), an IK solution whose arm and open gripper
  touch nothing but the task's objects (:meth:`XEmbodyEnv.arm_contacts`), over the env's random
  IK starts;
- **payload**: at that solution, the static joint torque that holds the arm and gripper against
  gravity with the task's heaviest object in the hand (MuJoCo's ``qfrc_bias`` at rest plus
  ``J^T m g`` at the grip site) is within each arm motor's limit (its ``actuator_ctrlrange``: the
  URDF ``effort`` for a ``mujoco_urdf`` arm), with :data:`PAYLOAD_MARGIN` to spare for motion.

``xembody collect`` runs both after the reach check for registered URDF arms
(:func:`xembody.envs.reach.refuse_unreachable`).
"""

from __future__ import annotations

from itertools import product
from typing import Any

import numpy as np

__all__ = ["PAYLOAD_MARGIN", "grasp_pose_problems"]

#: the static torque may use at most this fraction of a motor's limit (the rest moves the arm)
PAYLOAD_MARGIN = 0.8


def grasp_pose_problems(env: Any, region: tuple[tuple[float, float], ...]) -> list[str]:
    """Why ``env``'s arm cannot hold the task's objects at the corners of ``region`` (canonical
    frame, m, gripper down; :attr:`xembody.tasks.TaskSpec.reach_region`); empty: it can."""
    import mujoco

    m, d = env.model, env.data
    name, task = env.robot.name, env.task.name
    mass = max(
        float(m.body_subtreemass[m.body(o.sim_name).id])
        for o in env.task.objects
        if o.kind == "body"
    )
    limits = np.abs(m.actuator_ctrlrange[: env.dof, 1])
    problems: list[str] = []
    worst: tuple[float, str] | None = None
    scratch = mujoco.MjData(m)  # never the simulated data
    dofs = np.asarray(env._qvel_idx)
    for corner in product(*region):
        T = env.task.start_pose()
        T[:3, 3] = corner
        where = f"grasp pose {tuple(round(c, 3) for c in corner)}"
        q, why = env.contact_free_ik(T)
        if q is None:
            problems.append(f"{where} (gripper down): {why}")
            continue
        scratch.qpos[:] = d.qpos
        scratch.qpos[env._qpos_idx] = q
        mujoco.mj_forward(m, scratch)
        jac = np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, scratch, jac, None, env._site_id)
        # at rest the motors supply qfrc_bias (gravity) minus J^T F for the object's weight
        # F = (0, 0, -m g) pulling the hand down
        lift = np.array([0.0, 0.0, -mass * m.opt.gravity[2]])  # -F, N
        torque = scratch.qfrc_bias[dofs] + jac[:, dofs].T @ lift
        use = np.abs(torque) / limits
        j = int(np.argmax(use))
        if worst is None or use[j] > worst[0]:
            worst = (
                float(use[j]),
                f"{where}: joint {j + 1} {abs(torque[j]):.1f} of {limits[j]:g} N m",
            )
    if worst is not None and worst[0] > PAYLOAD_MARGIN:
        problems.append(
            f"payload: holding the {mass:.3f} kg object needs {worst[0]:.0%} of a motor's limit "
            f"({worst[1]}; at most {PAYLOAD_MARGIN:.0%})"
        )
    return [f"robot {name!r} cannot do task {task!r}: {p}" for p in problems]
