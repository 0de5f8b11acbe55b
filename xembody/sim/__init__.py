"""The simulation layer: MuJoCo / robosuite models of the robots, and the checks that use them.

- :mod:`~xembody.sim.urdf_mjcf`: a registered URDF arm compiled into a robosuite robot's MJCF;
  :mod:`~xembody.sim.urdf_robot` registers it with robosuite at run time,
  :mod:`~xembody.sim.overlaps` excludes the contacts of parts that overlap at every pose,
  :mod:`~xembody.sim.convex_pieces` splits an own gripper's meshes, :mod:`~xembody.sim.jaw_gap`
  measures its width range.
- :mod:`~xembody.sim.reference` (robosuite) and :mod:`~xembody.sim.fetch_reference`
  (gymnasium-robotics): the simulator's own reading of a robot, over the shared readings of
  :mod:`~xembody.sim.readings`.
- :mod:`~xembody.sim.check`: ``xembody robots check``, URDF kinematics against that reading;
  :mod:`~xembody.sim.register`: ``xembody robots register --simulate``.
- :mod:`~xembody.sim.mjcf_export`: a serial chain of a MuJoCo model written as a URDF.
- :mod:`~xembody.sim.runtime`: process defaults applied before robosuite loads.

Layer: imported by :mod:`xembody.envs`, :mod:`xembody.collect` and the CLI; imports only the core
(:mod:`xembody.robots`, :mod:`xembody.normalize`). Importing this package imports no simulator.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from xembody._lazy import lazy_exports

if TYPE_CHECKING:
    from xembody.sim.check import check_robot, check_robots
    from xembody.sim.register import register_simulated_robot

__all__ = ["check_robot", "check_robots", "register_simulated_robot"]

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "check_robot": "xembody.sim.check",
        "check_robots": "xembody.sim.check",
        "register_simulated_robot": "xembody.sim.register",
    },
)
