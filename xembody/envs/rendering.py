"""Fast software rendering for robosuite scenes (no shadows, reflections or multisampling).

``render_quality="fast"`` (default) turns shadows and reflections off and sets
``model.vis.quality.offsamples = 0``; the offscreen context is rebuilt so the multisample setting
takes effect. ``"full"`` keeps robosuite's default look.
"""

from __future__ import annotations

from typing import Any

from xembody.errors import UsageError

RENDER_QUALITIES: tuple[str, ...] = ("fast", "full")


def check_render_quality(value: str) -> str:
    if value not in RENDER_QUALITIES:
        raise UsageError(
            f"render_quality: expected one of {list(RENDER_QUALITIES)}, found {value!r}"
        )
    return value


def apply_fast_rendering(rs_env: Any) -> None:
    """Strip shadows, reflections and multisampling from ``rs_env``'s model and renderer."""
    import mujoco
    from robosuite.utils.binding_utils import MjRenderContextOffscreen

    sim = rs_env.sim
    model = sim.model._model
    model.vis.quality.offsamples = 0
    model.light_castshadow[:] = 0
    model.mat_reflectance[:] = 0.0
    if sim._render_context_offscreen is not None:
        ctx = MjRenderContextOffscreen(sim, device_id=rs_env.render_gpu_device_id)
        ctx.vopt.geomgroup[0] = 1 if rs_env.render_collision_mesh else 0
        ctx.vopt.geomgroup[1] = 1 if rs_env.render_visual_mesh else 0
        ctx.scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        ctx.scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
