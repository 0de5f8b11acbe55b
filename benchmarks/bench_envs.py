"""Environment steps per second with two 128x128 cameras, software rendering (MUJOCO_GL=egl).

- xembody: ``xembody.envs.make("Lift", "panda")`` (fast rendering: no shadows / reflections,
  ``offsamples = 0``, target-tracking OSC, URDF-FK state), stepping a zero action.
- robosuite default: ``robosuite.make("Lift", robots="Panda")`` with the same two cameras at the same
  size, default rendering and its default delta OSC, stepping a zero action.
- floor: the same compiled model stepped and rendered with the raw MuJoCo API (``mj_step`` x the
  robosuite substeps, ``mujoco.Renderer`` for both cameras, fast settings), no Python env logic.

All three run in this process, one after the other, on the same machine.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from benchmarks._table import BenchRow

SIZE = 128
WARMUP, STEPS = 10, 100
FIGURE = f"Lift-Panda steps/s, 2 cameras {SIZE}x{SIZE}"


def _rate(step: Any, n: int = STEPS) -> float:
    for _ in range(WARMUP):
        step()
    t0 = time.perf_counter()
    for _ in range(n):
        step()
    return n / (time.perf_counter() - t0)


def xembody_rate() -> tuple[float, Any]:
    import xembody.envs as xe

    env = xe.make("Lift", "panda", image_size=SIZE)
    env.reset(seed=0)
    hold = np.array([0, 0, 0, 0, 0, 0, 1], dtype=np.float32)
    return _rate(lambda: env.step(hold)), env


def robosuite_rate() -> float:
    from xembody.sim.runtime import import_robosuite

    rs = import_robosuite()
    env = rs.make(
        "Lift",
        robots="Panda",
        has_renderer=False,
        has_offscreen_renderer=True,
        use_camera_obs=True,
        camera_names=["agentview", "robot0_eye_in_hand"],
        camera_heights=SIZE,
        camera_widths=SIZE,
        hard_reset=False,
        horizon=10**6,
        ignore_done=True,
    )
    env.reset()
    zero = np.zeros(env.action_dim)
    rate = _rate(lambda: env.step(zero))
    env.close()
    return rate


def floor_rate(env: Any) -> float:
    import mujoco

    model = env.rs_env.sim.model._model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    substeps = round(env.rs_env.control_timestep / env.rs_env.model_timestep)
    renderer = mujoco.Renderer(model, SIZE, SIZE)
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
    cams = [model.camera("agentview").id, model.camera("robot0_eye_in_hand").id]

    def step() -> None:
        for _ in range(substeps):
            mujoco.mj_step(model, data)
        for cam in cams:
            renderer.update_scene(data, camera=cam)
            renderer.render()

    rate = _rate(step)
    renderer.close()
    return rate


def run() -> list[BenchRow]:
    xe_rate, env = xembody_rate()
    floor = floor_rate(env)
    env.close()
    rs_rate = robosuite_rate()
    return [
        BenchRow(FIGURE, xe_rate, rs_rate, "robosuite default rendering", "steps/s"),
        BenchRow(FIGURE, xe_rate, floor, "floor: raw mj_step + mujoco.Renderer", "steps/s"),
    ]


if __name__ == "__main__":
    from benchmarks._table import format_table

    print(format_table(run()))
