"""``xembody robots register --simulate``: a registered URDF arm made a simulated robot.

:func:`register_simulated_robot` registers the arm as :func:`xembody.robots.register.register_robot`
does, and before the entry is written it gives it the ``mujoco_urdf`` simulator
(:func:`xembody.sim.urdf_robot.simulated_config`: the URDF compiled by MuJoCo, a robosuite
parallel gripper attached at ``ee_link`` with its grip site as ``T_ee_tcp``, or the URDF's own
gripper joints with the TCP at ``tcp_offset``, initial joints by IK). The entry is written only if
``xembody robots check`` (:func:`xembody.sim.check.check_robot`, URDF FK against the simulator's
TCP site) passes on it.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Unpack

from xembody.errors import ConfigError
from xembody.robots.config import RobotConfig
from xembody.robots.register import EntryFields, Registration, register_robot
from xembody.robots.transforms import IDENTITY

__all__ = ["SIM_CHECK_SAMPLES", "SIM_GRIPPERS", "SIM_TABLE_Z", "register_simulated_robot"]

#: ``--gripper`` of a simulated registration.
SIM_GRIPPERS: tuple[str, ...] = ("auto", "parallel", "urdf")
#: The table top in the canonical frame of an arm at the common mount (robosuite's table at 0.8 m,
#: the base at 0.912 m): the lower bound of a simulated arm's estimated workspace.
SIM_TABLE_Z = -0.112
#: Joint samples of the check a simulated registration must pass before it is written.
SIM_CHECK_SAMPLES = 50


def register_simulated_robot(
    name: str,
    *,
    urdf: str | os.PathLike[str],
    ee_link: str,
    gripper_width: tuple[float, float] | None = None,
    registry: str | os.PathLike[str] | None = None,
    lock_timeout: float = 60.0,
    gripper: str = "auto",
    **fields: Unpack[EntryFields],
) -> Registration:
    """Register ``name`` with the ``mujoco_urdf`` simulator; see the module docstring.

    ``gripper``: ``auto`` (``urdf`` when ``gripper_joints`` are given, else ``parallel``),
    ``parallel`` or ``urdf``. Without ``gripper_width`` the width range is measured (own gripper)
    or the attached gripper's. Raises what :func:`~xembody.robots.register.register_robot` raises,
    and :class:`~xembody.errors.ConfigError` when the simulated arm fails its check; on any error
    the registry file is left untouched.
    """
    if gripper not in SIM_GRIPPERS:
        raise ConfigError(f"--gripper: expected one of {list(SIM_GRIPPERS)}, found {gripper!r}")
    if fields.get("base_transform", IDENTITY) != IDENTITY:
        raise ConfigError(
            "--base-transform: a simulated URDF arm's base is its base link (identity)"
        )
    has_joints = bool(fields.get("gripper_joints", ()))
    mode = gripper if gripper != "auto" else ("urdf" if has_joints else "parallel")
    if mode == "parallel" and fields.get("tcp_offset", IDENTITY) != IDENTITY:
        raise ConfigError(
            "--tcp-offset: with an attached parallel gripper its grip site is the TCP"
        )

    def complete(config: RobotConfig, estimated: bool) -> RobotConfig:
        return _simulated(config, estimated, mode=mode, gripper_width=gripper_width)

    return register_robot(
        name,
        urdf=urdf,
        ee_link=ee_link,
        gripper_width=gripper_width,
        registry=registry,
        lock_timeout=lock_timeout,
        complete=complete,
        **fields,
    )


def _simulated(
    config: RobotConfig,
    estimated: bool,
    *,
    mode: str,
    gripper_width: tuple[float, float] | None,
) -> RobotConfig:
    """``config`` with its simulator, checked; raises :class:`ConfigError` when the check fails."""
    from xembody.sim.check import AXIS_TOL_DEG, check_robot
    from xembody.sim.urdf_robot import own_gripper_jaws, simulated_config

    name, ee_link = config.name, config.ee_link
    config = simulated_config(config, gripper=mode, width=gripper_width)
    if estimated:  # mounted at the common place: its workspace reaches down to the table
        (x, y, (z0, z1)) = config.workspace
        config = dataclasses.replace(config, workspace=(x, y, (min(z0, SIM_TABLE_Z), z1)))
    check = check_robot(config, samples=SIM_CHECK_SAMPLES)
    axes_off = max(check.approach_err_max_deg, check.closing_err_max_deg) > AXIS_TOL_DEG
    if mode == "urdf" and axes_off:
        raise ConfigError(
            f"robot {name!r}: the TCP axes at --ee-link {ee_link!r} are "
            f"{check.approach_err_max_deg:.1f} deg (z) and {check.closing_err_max_deg:.1f} deg "
            f"(y) from the axes of its own gripper's jaws ({own_gripper_jaws(config)}; "
            "approach: gripper root -> jaw centres, closing: fixed -> moving jaw, jaws closed as "
            f"far as the Lift cube), more than {AXIS_TOL_DEG:g}: these jaws give no TCP axes the "
            "check can verify (a jaw that swings open carries its centre sideways); register the "
            "arm with "
            "--gripper parallel instead; nothing written"
        )
    if not check.passed:
        raise ConfigError(
            f"robot {name!r}: the simulated arm disagrees with its URDF ({'; '.join(check.failures)}); "
            "nothing written"
        )
    return config
