"""Fast software rendering for robosuite scenes (no shadows, reflections or multisampling).

``render_quality="fast"`` (default) turns shadows and reflections off and sets
``model.vis.quality.offsamples = 0``; the MuJoCo render context is rebuilt so the multisample setting
takes effect. ``"full"`` keeps robosuite's default look.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

from xembody.errors import check_choice

RENDER_QUALITIES: tuple[str, ...] = ("fast", "full")


def check_render_quality(value: str) -> str:
    return check_choice("render_quality", value, RENDER_QUALITIES)


@contextlib.contextmanager
def cameras_off(rs_env: Any) -> Iterator[None]:
    """Within the block, ``rs_env.step`` renders no camera images (its image observables are
    disabled, then enabled again; the physics is untouched). For steps no observation is read
    from, such as the gripper calibration's; the next reset renders them afresh."""
    names = [n for n, o in rs_env._observables.items() if n.endswith(("_image", "_depth"))]
    enabled = {n: rs_env._observables[n].is_enabled() for n in names}
    for name in names:
        rs_env.modify_observable(name, "enabled", False)
    try:
        yield
    finally:
        for name in names:
            rs_env.modify_observable(name, "enabled", enabled[name])


def apply_fast_rendering(rs_env: Any) -> None:
    """Strip shadows, reflections and multisampling from ``rs_env``'s model and renderer."""
    import mujoco

    sim = rs_env.sim
    model = sim.model._model
    model.vis.quality.offsamples = 0
    model.light_castshadow[:] = 0
    model.mat_reflectance[:] = 0.0
    ctx = sim._render_context_offscreen
    if ctx is not None:
        # rebuild the MuJoCo render context in the same GL context (offsamples is read there)
        ctx.gl_ctx.make_current()
        ctx.con.free()
        ctx._set_mujoco_context_and_buffers()
        ctx.scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        ctx.scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
