"""Body pairs that penetrate at every joint configuration are found; ones that separate are not."""

from __future__ import annotations

import mujoco
import pytest

from xembody.sim.overlaps import persistent_overlaps

#: ``hub`` turns about z inside ``housing`` (a sphere on the axis: always inside the box); ``arm``
#: swings a box past ``post``, touching it in some configurations only.
XML = """
<mujoco>
  <worldbody>
    <body name="housing">
      <geom type="box" size="0.05 0.05 0.05"/>
      <body name="hub">
        <joint name="spin" type="hinge" axis="0 0 1" range="-3 3"/>
        <geom type="sphere" size="0.02" pos="0 0 0.06"/>
        <body name="arm">
          <joint name="swing" type="hinge" axis="0 0 1" range="-1.5 1.5"/>
          <geom type="box" size="0.2 0.01 0.01" pos="0.3 0 0.2"/>
        </body>
      </body>
    </body>
    <body name="post" pos="0.35 0.3 0.2"><geom type="box" size="0.02 0.02 0.05"/></body>
  </worldbody>
</mujoco>
"""


def test_only_the_pair_that_never_separates_is_found() -> None:
    model = mujoco.MjModel.from_xml_string(XML)
    [overlap] = persistent_overlaps(model)
    assert (overlap.body1, overlap.body2) == ("housing", "hub")
    assert overlap.depth == pytest.approx(0.01, abs=1e-3)  # sphere bottom 0.04, box top 0.05
    assert str(overlap) == "housing / hub (10.0 mm deep at every pose)"


def test_a_model_without_contacts_has_no_overlaps() -> None:
    model = mujoco.MjModel.from_xml_string(XML.replace('pos="0 0 0.06"', 'pos="0 0 0.2"'))
    assert persistent_overlaps(model) == ()
