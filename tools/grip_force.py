"""How hard each gripper squeezes the Lift cube (not part of `make test`).

Runs the scripted expert on each robot and, at the first step the cube has risen 4 mm, sums the
normal forces of the gripper's contacts on the cube (MuJoCo ``mj_contactForce``); prints the
sums over ``--episodes`` episodes (seeds 1000...) and the expert's successes. With
``--finger-cap N`` the gripper's actuator force limits are set to +-N first (to try a stronger
grip). The measurements behind README "Known limits" (Jaco's fingers) and the own-gripper force
cap (``xembody.sim.urdf_mjcf.GRIP_FORCE``). Example::

    python tools/grip_force.py --task Lift --robots panda,ur5e,kinova3,iiwa,jaco
"""

from __future__ import annotations

import argparse

import numpy as np


def squeeze(task: str, robot: str, episodes: int, cap: float | None) -> tuple[list[float], int]:
    """(normal-force sums in N at the first 4 mm of lift, successful episodes)."""
    import mujoco

    import xembody.envs as xe
    from xembody.envs.experts import make_expert

    env = xe.make(task, robot, obs_mode="lowdim")
    expert = make_expert(task, seed=0)
    m, d = env.rs_env.sim.model._model, env.rs_env.sim.data._data
    if cap is not None:
        ids = [m.actuator(n).id for n in env._gripper.actuators]
        m.actuator_forcerange[ids] = [-cap, cap]
    cube = m.geom("cube_g0").id
    f6 = np.zeros(6)
    forces, wins = [], 0
    for ep in range(episodes):
        obs, _ = env.reset(seed=1000 + ep)
        expert.reset()
        rest, measured = obs["object_state"][2], False
        for _ in range(env.task.horizon):
            obs, _, success, truncated, _ = env.step(expert.act(obs))
            if not measured and obs["object_state"][2] > rest + 0.004:
                total = 0.0
                for i in range(d.ncon):
                    c = d.contact[i]
                    if cube not in (c.geom1, c.geom2):
                        continue
                    other = c.geom2 if c.geom1 == cube else c.geom1
                    if "gripper" in (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, other) or ""):
                        mujoco.mj_contactForce(m, d, i, f6)
                        total += abs(f6[0])
                forces.append(total)
                measured = True
            if success or truncated:
                wins += bool(success)
                break
    env.close()
    return forces, wins


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="Lift")
    ap.add_argument("--robots", default="panda,ur5e,kinova3,iiwa,jaco")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--finger-cap", type=float, default=None)
    args = ap.parse_args()
    for robot in args.robots.split(","):
        forces, wins = squeeze(args.task, robot, args.episodes, args.finger_cap)
        print(
            f"{robot:10s} squeeze {np.round(forces, 1).tolist()} N  expert {wins}/{args.episodes}"
        )


if __name__ == "__main__":
    main()
