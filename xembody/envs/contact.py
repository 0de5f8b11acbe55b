"""Rigid contacts for the task scene: the table, the bins and the task objects barely give.

robosuite builds every geom with MuJoCo's soft defaults (``solref (0.02, 1)``, ``solimp (0.9,
0.95, 0.001)``). Under a grasp that is not physical: the Robotiq 2F-85's fingertips move down
along their linkage arc as they close and drag the 0.06 kg Lift cube 3.5 mm *into* the table with
about 30 N, while panda's straight fingers sink it 0.3 mm (README, "What it found"). The finished
grasp then looks different per gripper in the common state (TCP 9.6 mm above the cube centre on
ur5e, 5.5 mm on panda), and a pooled policy reads "grasped" from the wrong cue.

:func:`stiffen_scene` gives the scene's geoms (everything outside the robot: floor, table, bins,
objects) the stiffest contact MuJoCo allows at robosuite's 2 ms step: time constant 2 x timestep
(MuJoCo's lower bound) and impedance 0.99-0.999. MuJoCo mixes a contact's parameters from its two
geoms, so a robot-object contact is half as stiff as object-table. Measured with the Lift expert:
the cube sinks 0.06 mm on ur5e instead of 3.5 (``tests/envs/test_contact.py``).
"""

from __future__ import annotations

from typing import Any

#: (time constant s, damping ratio): the time constant is MuJoCo's floor, 2 x robosuite's 2 ms step
RIGID_SOLREF: tuple[float, float] = (0.004, 1.0)
#: (impedance at zero and at full penetration, width m)
RIGID_SOLIMP: tuple[float, float, float] = (0.99, 0.999, 0.001)


def _robot_prefixes(rs_env: Any) -> tuple[str, ...]:
    prefixes: list[str] = []
    for robot in rs_env.robots:
        prefixes.append(robot.robot_model.naming_prefix)
        prefixes += [g.naming_prefix for g in robot.robot_model.grippers.values()]
        if robot.robot_model.mount is not None:
            prefixes.append(robot.robot_model.mount.naming_prefix)
    return tuple(prefixes)


def stiffen_scene(rs_env: Any) -> int:
    """Set rigid contact parameters on the scene's collision geoms and rebuild the simulation.

    Edits robosuite's model tree (``rs_env.model``, what later resets compile from), then reloads
    the simulator from it with ``reset_from_xml_string`` (robots and controllers rebind to the new
    sim). Returns the number of geoms changed.
    """
    solref = " ".join(str(v) for v in RIGID_SOLREF)
    solimp = " ".join(str(v) for v in RIGID_SOLIMP)
    skip = _robot_prefixes(rs_env)
    changed = 0
    stack = [rs_env.model.worldbody]
    while stack:
        element = stack.pop()
        for child in element:
            if child.tag == "body" and child.get("name", "").startswith(skip):
                continue
            if child.tag == "body":
                stack.append(child)
            elif child.tag == "geom" and _collides(child):
                child.set("solref", solref)
                child.set("solimp", solimp)
                changed += 1
    rs_env.reset_from_xml_string(rs_env.model.get_xml())
    return changed


def _collides(geom: Any) -> bool:
    """Whether a geom element takes part in contacts (MuJoCo's defaults are contype 1, conaffinity 1)."""
    return geom.get("contype", "1") != "0" or geom.get("conaffinity", "1") != "0"


__all__ = ["RIGID_SOLIMP", "RIGID_SOLREF", "stiffen_scene"]
