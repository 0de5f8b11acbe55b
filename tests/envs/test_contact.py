"""The rigid table (xembody/envs/contact.py): a Robotiq grasp no longer sinks the cube into the
table (README, "What it found")."""

from __future__ import annotations

import numpy as np

import xembody.envs as xe
from xembody.envs.contact import ARENA_SOLMIX, RIGID_SOLIMP, RIGID_SOLREF


def test_the_arena_is_rigid_and_dominant_and_the_objects_keep_robosuites_contacts() -> None:
    env = xe.make("Lift", "ur5e", obs_mode="lowdim")
    model = env.unwrapped.model
    names = {model.geom(i).name: i for i in range(model.ngeom)}
    for arena in ("table_collision", "floor"):
        np.testing.assert_allclose(model.geom_solref[names[arena]], RIGID_SOLREF)
        np.testing.assert_allclose(model.geom_solimp[names[arena]][:3], RIGID_SOLIMP)
        assert model.geom_solmix[names[arena]] == ARENA_SOLMIX
    kept = [names["cube_g0"]] + [i for n, i in names.items() if "fingertip" in n]
    assert len(kept) > 1
    for i in kept:  # robosuite's own parameters: the cube's (0.02, 1), the gripper's
        assert model.geom_solref[i][0] > RIGID_SOLREF[0]
        assert model.geom_solmix[i] == 1.0
    env.close()


def test_a_robotiq_grasp_does_not_press_the_cube_into_the_table() -> None:
    """ur5e's 2F-85 fingertips drag the cube down as they close: with robosuite's soft defaults it
    sank 3.5 mm during the close; on the rigid table it sinks less than 0.3 mm."""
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
