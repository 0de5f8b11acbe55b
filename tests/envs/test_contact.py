"""The task scene's rigid contacts (xembody/envs/contact.py): a Robotiq grasp no longer sinks the
cube into the table (README, "What it found")."""

from __future__ import annotations

import numpy as np

import xembody.envs as xe
from xembody.envs.contact import RIGID_SOLIMP, RIGID_SOLREF


def test_scene_geoms_are_rigid_and_robot_geoms_keep_their_own() -> None:
    env = xe.make("Lift", "ur5e", obs_mode="lowdim")
    model = env.unwrapped.model
    names = {model.geom(i).name: i for i in range(model.ngeom)}
    for scene in ("cube_g0", "table_collision"):
        np.testing.assert_allclose(model.geom_solref[names[scene]], RIGID_SOLREF)
        np.testing.assert_allclose(model.geom_solimp[names[scene]][:3], RIGID_SOLIMP)
    fingertips = [i for n, i in names.items() if n.startswith("gripper0_") and "fingertip" in n]
    assert fingertips
    for i in fingertips:
        assert model.geom_solref[i][0] != RIGID_SOLREF[0] or model.geom_solimp[i][0] != 0.99
    env.close()


def test_a_robotiq_grasp_does_not_press_the_cube_into_the_table() -> None:
    """ur5e's 2F-85 fingertips drag the cube down as they close: with robosuite's soft defaults it
    sank 3.5 mm during the close; the rigid scene holds it within 0.3 mm."""
    env = xe.make("Lift", "ur5e", obs_mode="lowdim")
    expert = xe.make_expert("Lift", seed=0)
    obs, _ = env.reset(seed=1000)
    expert.reset()
    heights = []
    for _ in range(80):
        action = expert.act(obs)
        if action[6] < 0.5:
            heights.append(float(obs["object_state"][2]))
            if expert.ep.phase >= 3:
                break
        obs, *_ = env.step(action)
    env.close()
    assert len(heights) >= 4, "the expert never closed"
    sink_mm = 1000 * (heights[0] - min(heights))
    assert sink_mm < 0.3, f"the cube sank {sink_mm:.2f} mm into the table while the fingers closed"
