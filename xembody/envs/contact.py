"""A rigid table: the arena's geoms (floor, table, bins) do not give under a grasp.

robosuite builds every geom with MuJoCo's soft defaults (``solref (0.02, 1)``, ``solimp (0.9,
0.95, 0.001)``). Under a grasp that is not physical: the Robotiq 2F-85's fingertips move down
along their linkage arc as they close and drag the 0.06 kg Lift cube 3.5 mm *into* the table with
about 30 N, while panda's straight fingers sink it 0.3 mm (README, "What it found"). The finished
grasp then looks different per gripper in the common state (TCP 9.6 mm above the cube centre on
ur5e, 5.5 mm on panda), and the demonstrations' switch from "hold" to "lift" happens at a
different state per gripper.

:func:`rigid_arena` gives the arena's collision geoms the stiffest contact MuJoCo allows at
robosuite's 2 ms step (time constant 2 x timestep, MuJoCo's lower bound; impedance 0.99-0.999) and
a dominant ``solmix``, so a contact between the arena and an object or a finger takes the arena's
parameters, while the contacts between the fingers and the objects keep robosuite's. (Making the
objects rigid too was measured and rejected: README, "What it found".)
"""

from __future__ import annotations

from typing import Any

#: (time constant s, damping ratio): the time constant is MuJoCo's floor, 2 x robosuite's 2 ms step
RIGID_SOLREF: tuple[float, float] = (0.004, 1.0)
#: (impedance at zero and at full penetration, width m)
RIGID_SOLIMP: tuple[float, float, float] = (0.99, 0.999, 0.001)
#: weight of the arena's parameters when MuJoCo mixes a contact's two geoms (the other has 1)
ARENA_SOLMIX = 1e4


def _skipped_bodies(rs_env: Any) -> tuple[str, ...]:
    """Names of the top-level bodies that are not the arena: the robots and the task objects."""
    names = [robot.robot_model.root_body for robot in rs_env.robots]
    names += [obj.root_body for obj in rs_env.model.mujoco_objects]
    return tuple(names)


def rigid_arena(rs_env: Any) -> int:
    """Set rigid, dominant contact parameters on the arena's collision geoms; rebuild the sim.

    Edits robosuite's model tree (``rs_env.model``, what later resets compile from), then reloads
    the simulator from it with ``reset_from_xml_string`` (robots and controllers rebind to the new
    sim). Returns the number of geoms changed.
    """
    skip = set(_skipped_bodies(rs_env))
    attributes = {
        "solref": " ".join(str(v) for v in RIGID_SOLREF),
        "solimp": " ".join(str(v) for v in RIGID_SOLIMP),
        "solmix": str(ARENA_SOLMIX),
    }
    changed = 0
    stack = [child for child in rs_env.model.worldbody if child.get("name") not in skip]
    while stack:
        element = stack.pop()
        if element.tag == "body":
            stack.extend(element)
        elif element.tag == "geom" and _collides(element):
            for key, value in attributes.items():
                element.set(key, value)
            changed += 1
    rs_env.reset_from_xml_string(rs_env.model.get_xml())
    return changed


def _collides(geom: Any) -> bool:
    """Whether a geom takes part in contacts (MuJoCo's defaults are contype 1, conaffinity 1)."""
    return geom.get("contype", "1") != "0" or geom.get("conaffinity", "1") != "0"


__all__ = ["ARENA_SOLMIX", "RIGID_SOLIMP", "RIGID_SOLREF", "rigid_arena"]
