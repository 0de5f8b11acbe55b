"""Finger-pad gap by URDF FK of the gripper joints, against the simulator's own pad boxes."""

from __future__ import annotations

import numpy as np
import pytest

from xembody.errors import ConfigError, RecordingError
from xembody.robots.config import GripperConfig
from xembody.robots.pads import pad_gap
from xembody.robots.registry import load_registry


@pytest.mark.parametrize("name", ["ur5e", "jaco"])
def test_pad_gap_equals_the_simulators_pad_boxes(name: str) -> None:
    import mujoco

    from xembody.sim.reference import sim_reference, tcp_axes_from_geometry

    config = load_registry()[name]
    assert config.simulator is not None
    sim = sim_reference(config.simulator.robot)
    axes = tcp_axes_from_geometry(sim.gripper_geometry(sim.init_qpos))
    env = sim.env
    env.reset()
    start, end = sim._gripper_action
    action = np.zeros(env.action_dim)
    qs, widths = [], []
    for cmd in (-1.0, 1.0):  # open, then close: the linkage passes through every width
        action[start:end] = cmd
        for _ in range(30):
            env.step(action)
            sim.data.qpos[:] = env.sim.data._data.qpos
            mujoco.mj_kinematics(sim.model, sim.data)
            qs.append(np.array(env.sim.data._data.qpos[sim._gripper_qadr]))
            widths.append(sim.pad_width(axes.closing_site))
    env.reset()
    gap = pad_gap(config, np.stack(qs))
    assert max(widths) - min(widths) > 0.03  # the sweep spans centimetres of the range
    np.testing.assert_allclose(gap, widths, atol=5e-4)


def test_pad_gap_needs_every_gripper_joint() -> None:
    config = load_registry()["ur5e"]
    with pytest.raises(RecordingError, match=r"needs every gripper joint"):
        pad_gap(config, np.zeros((3, 1)))


def test_pads_config_errors() -> None:
    joints = ("a", "b")
    with pytest.raises(ConfigError, match=r"gripper.pads\['p'\].joints: \['c'\] not in"):
        GripperConfig(
            joint_names=joints,
            qpos_open=1.0,
            pads=(
                {"side": "left", "link": "p", "joints": ["c"]},
                {"side": "right", "link": "q", "joints": ["b"]},
            ),
        )
    with pytest.raises(ConfigError, match=r"at least one 'left' and one 'right' pad"):
        GripperConfig(
            joint_names=joints, qpos_open=1.0, pads=({"side": "left", "link": "p", "joints": []},)
        )
    with pytest.raises(ConfigError, match=r"expected entries \{'side', 'link', 'joints'\}"):
        GripperConfig(joint_names=joints, qpos_open=1.0, pads=({"side": "left"},))
    with pytest.raises(ConfigError, match=r"gripper.pads.side: expected one of"):
        GripperConfig(
            joint_names=joints,
            qpos_open=1.0,
            pads=({"side": "up", "link": "p", "joints": []},),
        )


def test_registry_round_trips_pads() -> None:
    from xembody.robots.registry import parse_registry_text, registry_to_json

    registry = load_registry()
    configs = {n: registry[n] for n in ("ur5e", "panda")}
    again = parse_registry_text(registry_to_json(configs), "registry.json")
    assert again["ur5e"].gripper.pads == configs["ur5e"].gripper.pads
    assert len(again["ur5e"].gripper.pads) == 2
    assert again["panda"].gripper.pads == ()
