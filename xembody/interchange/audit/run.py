"""``xembody audit SOURCE``: read a dataset xembody did not write and name its conventions.

:func:`audit` opens the source (:mod:`~xembody.interchange.audit.sources`), maps its fields to
roles (:mod:`~xembody.interchange.audit.sources.fields`), checks every episode (finite numbers,
at least two steps) and runs the inference (:mod:`~xembody.interchange.audit.infer`). Bad input
raises one :class:`~xembody.errors.XEmbodyError` naming the field; what the data cannot tell is
reported as undetermined, never raised.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence

import numpy as np

from xembody.errors import DatasetError
from xembody.interchange.audit.data import AuditData, AuditEpisode
from xembody.interchange.audit.report import AuditResult
from xembody.interchange.audit.sources import open_source
from xembody.interchange.audit.sources.fields import FieldMap, episodes, resolve


def audit(
    source: str | os.PathLike[str],
    *,
    robot: str | None = None,
    registry: str | os.PathLike[str] | None = None,
    state_key: str | Sequence[str] | None = None,
    action_key: str | Sequence[str] | None = None,
    joints_key: str | Sequence[str] | None = None,
    timestamp_key: str | None = None,
    layout: str | None = None,
    progress: bool = False,
) -> AuditResult:
    """Audit ``source`` (module docstring). ``robot``: a registered robot whose forward
    kinematics the joints are checked against (``registry``: a user registry file);
    ``progress``: show the reading of the episodes (:mod:`xembody._progress`)."""
    started = time.perf_counter()
    config = None
    if robot is not None:
        from xembody.robots.registry import load_registry

        config = load_registry(registry)[robot]
    raw = open_source(source, layout)
    fmap = resolve(
        raw, state_key=state_key, action_key=action_key, joints_key=joints_key,
        timestamp_key=timestamp_key, robot=config,
    )  # fmt: skip
    data = load(raw, fmap, config, progress=progress)
    from xembody.interchange.audit.infer import infer

    findings, conventions, summary = infer(data)
    return AuditResult(
        source=str(raw.path),
        layout=raw.layout,
        num_episodes=len(data.episodes),
        num_steps=data.num_steps,
        findings=tuple(findings),
        conventions=conventions,
        columns=data.columns,
        robot=robot,
        seconds=time.perf_counter() - started,
        search=summary,
        keys=dict(fmap.keys),
    )


def load(
    raw: object, fmap: FieldMap, config: object = None, *, progress: bool = False
) -> AuditData:
    """Every episode of ``raw`` under ``fmap``, checked; the :class:`AuditData` the inference
    reads. No end-effector state and no joints of a robot for forward kinematics is an error
    naming the ``state`` field."""
    from xembody.interchange.audit.sources import RawSource
    from xembody.robots.config import RobotConfig

    assert isinstance(raw, RawSource)
    robot = config if isinstance(config, RobotConfig) else None
    keys = fmap.keys
    if not keys["state"] and not (keys["joints"] and robot is not None):
        joints = (
            "; the joints need --robot NAME for forward kinematics"
            if keys["joints"]
            else ", and no joints with --robot for forward kinematics"
        )
        raise DatasetError(
            f"{raw.path}, field 'state': no end-effector state found (looked for state, proprio, "
            f"eef_state or eef/tcp/cartesian pose fields; name it with --state-key){joints}"
        )
    from xembody._progress import progress_bar

    out: list[AuditEpisode] = []
    total = raw.num_episodes or 0
    bar = progress_bar(total, "audit: reading", "ep", enabled=progress and total > 0)
    names = raw.names.get(keys["joints"][0], ()) if keys["joints"] else ()
    for episode in episodes(raw, fmap):
        if robot is not None and episode.joints is not None:
            episode = _robot_joints(episode, robot, names)
        out.append(episode)
        bar.update(1)
    bar.close()  # not on an error: its one line is the message
    if not out:
        raise DatasetError(f"{raw.path}: no episodes")
    return AuditData(str(raw.path), raw.layout, out, fmap.columns(raw), raw.fps, robot)


def _robot_joints(episode: AuditEpisode, robot: object, names: tuple[str, ...]) -> AuditEpisode:
    """The episode's joints in the robot's order (by column names when the source has them);
    columns beyond the arm's named like its gripper joints, or following them, become the
    gripper joints."""
    from dataclasses import replace

    from xembody.robots.config import RobotConfig

    assert isinstance(robot, RobotConfig) and episode.joints is not None
    q = episode.joints
    plain = [n.removesuffix(".pos") for n in names]
    if plain and len(plain) == q.shape[1] and set(robot.joint_names) <= set(plain):
        arm = q[:, [plain.index(j) for j in robot.joint_names]]
        grip_names = [j for j in robot.gripper.joint_names if j in plain]
        grip = q[:, [plain.index(j) for j in grip_names]] if grip_names else None
    else:
        if q.shape[1] < robot.dof:
            from xembody.errors import RecordingError

            raise RecordingError(
                f"{episode.where}, field 'joints': {q.shape[1]} columns for the {robot.dof} "
                f"joints of {robot.name!r}"
            )
        arm, grip = q[:, : robot.dof], (q[:, robot.dof :] if q.shape[1] > robot.dof else None)
    gripper = episode.gripper_joints if episode.gripper_joints is not None else grip
    if gripper is not None and robot.gripper.joint_names and gripper.shape[1] not in (
        1, len(robot.gripper.joint_names)
    ):  # fmt: skip
        gripper = gripper[:, :1]
    return replace(episode, joints=np.asarray(arm), gripper_joints=gripper)


__all__ = ["audit", "load"]
