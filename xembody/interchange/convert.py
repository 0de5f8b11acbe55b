"""One :class:`SourceEpisode` -> one native :class:`~xembody.collect.recording.Episode`.

Rules (also in ``docs/interchange.md``), for a registered robot ``config``:

- **Joints by name.** Each registry joint is looked up among the source's joint names: exact name
  first, else the one source name that ends with ``_<name>`` or ``<name>`` ends with ``_<source>``
  (``robot0_joint1`` matches ``joint1``). Missing joints raise :class:`RecordingError` listing
  what is missing and what the source has; extra source columns are dropped (a source column named
  like a gripper joint of the registry becomes the gripper state). A source without names must
  have exactly DoF columns, taken in registry order.
- **Rate.** Times are ``timestamps`` (or ``k / fps``). Unless they already lie on the robot's
  control grid (``t0 + k / control_hz`` within :data:`GRID_TOLERANCE` of a period), the episode is
  resampled to ``control_hz`` by :func:`xembody.normalize.resample` (joints linear, TCP slerp,
  everything else - gripper, images, actions, reward, object state - by zero-order hold). Native
  timestamps start at 0 and are exactly ``k / control_hz``.
- **Gripper.** ``gripper_qpos`` (a different column count: the first column is the first
  gripper joint, repeated for the others), else ``gripper_width`` mapped by the registry's linear
  width -> qpos map (not clipped: a width outside the registry range stays outside, for the
  recording checks to refuse), else zero columns for a robot without gripper joints; a robot with
  gripper joints but a source without gripper state is an error.
- **Commanded opening** ``g[t]`` in [0, 1]: ``gripper_command`` if the source has it (kept as
  given: values outside [0, 1] are refused by the recording checks, never clipped), else the
  opening reached at ``t + 1`` (the last step keeps its own).
- **Filled fields.** ``joint_velocities``: the source's, else ``np.gradient`` of the joints over
  time. ``common_action``: recomputed from the joints exactly as the builder does
  (``[p[t+1]-p[t], rpy(R[t+1] R[t]^T), g[t]]``, scaled by 0.05 m / 0.5 rad; the last step's
  motion to the source's final pose, zero without one).
- **Final pose.** A source with the pose its last action reached (``final_joint_positions``, an
  xembody LeRobot export of format 3) keeps it when no resampling is needed (the recording's
  ``final/``); without it a dataset stores the first ``T - 1`` steps
  (:func:`xembody.collect.recording.executed_episode`).
  ``raw_action``: the source's ``actions`` if any, else the joint targets ``[q[t+1], g[t]]``
  (``q[T-1]`` on the last step). ``reward``: the source's, else zeros. ``object_state``: the
  source's, else ``(T, 0)``. No simulator state. ``success``: the source's flag, else any reward
  > 0; ``terminated`` = the source's flag, else ``success``.
"""

from __future__ import annotations

import numpy as np

from xembody.collect.recording import Episode, EpisodeMeta
from xembody.errors import ConfigError, RecordingError
from xembody.interchange.source import SourceEpisode
from xembody.robots.config import RobotConfig

#: Times within this fraction of a control period of the grid count as already on it.
GRID_TOLERANCE = 1e-3


def match_joints(
    wanted: tuple[str, ...], found: tuple[str, ...], where: str, what: str = "joint"
) -> list[int]:
    """Column index in ``found`` of every name in ``wanted`` (see the module docstring)."""
    index: list[int] = []
    missing: list[str] = []
    for name in wanted:
        if name in found:
            index.append(found.index(name))
            continue
        loose = [i for i, f in enumerate(found) if f.endswith("_" + name) or name.endswith("_" + f)]
        if len(loose) == 1:
            index.append(loose[0])
        else:
            missing.append(name)
    if missing:
        raise RecordingError(
            f"{where}, field 'joint_names': {what}s {missing} of the robot are not in the "
            f"recording; the recording has {list(found)} (the robot needs {list(wanted)})"
        )
    return index


def on_grid(t: np.ndarray, rate_hz: float) -> bool:
    """True if ``t  # (T,)`` is ``t[0] + k / rate_hz`` within :data:`GRID_TOLERANCE` periods."""
    grid = t[0] + np.arange(t.shape[0]) / rate_hz
    return bool(np.max(np.abs(t - grid)) * rate_hz <= GRID_TOLERANCE)


def source_times(source: SourceEpisode, fps: float | None) -> np.ndarray:
    """Sample times ``(T,)`` of ``source``: its timestamps, else ``k / fps`` (``fps`` wins)."""
    if source.timestamps is not None:
        from xembody.normalize.resample import check_timestamps

        try:
            return check_timestamps(source.timestamps)
        except RecordingError as exc:
            raise RecordingError(f"{source.where}, field {exc}") from None
    rate = fps if fps is not None else source.fps
    if rate is None:
        raise RecordingError(
            f"{source.where}: the recording has no timestamps and no rate; pass --fps HZ"
        )
    if not (np.isfinite(rate) and rate > 0):
        if fps is not None:
            raise ConfigError(f"--fps: expected a positive number of Hz, found {rate!r}")
        raise RecordingError(
            f"{source.where}, field fps: expected a positive number of Hz, found {rate!r}"
        )
    return np.arange(source.num_samples, dtype=np.float64) / float(rate)


def _gripper_state(
    config: RobotConfig,
    source: SourceEpisode,
    q_cols: np.ndarray,
    final: tuple[np.ndarray | None, np.ndarray | None] | None = None,
) -> np.ndarray:
    """Native gripper positions ``(T, G)`` (see the module docstring) of ``q_cols  # (T, n)``;
    ``final``: ``(gripper_qpos, gripper_width)`` of the final pose instead of the source's."""
    grip = config.gripper
    n = len(grip.joint_names)
    steps = q_cols.shape[0]
    if n == 0 or grip.type == "none":
        return np.zeros((steps, 0))
    g, width = (source.gripper_qpos, source.gripper_width) if final is None else final
    if g is None and source.joint_names is not None:
        hits = [i for i, name in enumerate(source.joint_names) if name in grip.joint_names]
        if hits:
            g = q_cols[:, hits]
    if g is not None:
        if g.shape[1] == n:
            return g
        return np.repeat(g[:, :1], n, axis=1)
    if width is not None:
        lo, hi = grip.width_range
        if hi == lo:
            raise RecordingError(
                f"{source.where}, field 'gripper_width': robot {config.name!r} has a zero "
                f"gripper.width_range [{lo}, {hi}]; give gripper_qpos instead"
            )
        # width_to_qpos's linear map without its clip: a width in millimetres must stay visible
        frac = (width - lo) / (hi - lo)
        first = grip.qpos_closed + frac * (grip.qpos_open - grip.qpos_closed)
        return np.repeat(first[:, None], n, axis=1)
    raise RecordingError(
        f"{source.where}, field 'gripper': robot {config.name!r} has gripper joints "
        f"{list(grip.joint_names)} but the recording has no gripper state (expected gripper "
        "joint positions or a gripper width in metres)"
    )


def outcome(reward: np.ndarray, success: bool | None, terminated: bool | None) -> tuple[bool, bool]:
    """``(success, terminated)`` of an episode: the source's flags, else any reward > 0 and
    ``terminated = success``."""
    won = bool(np.any(reward > 0)) if success is None else bool(success)
    return won, won if terminated is None else bool(terminated)


def to_native(
    config: RobotConfig,
    source: SourceEpisode,
    *,
    task: str,
    session: int,
    episode_id: int,
    instruction: str = "",
    fps: float | None = None,
    expert: str = "ingest",
    start: str = "native",
) -> Episode:
    """The native episode of ``source`` for robot ``config`` (see the module docstring)."""
    from xembody.normalize.gripper import qpos_to_opening
    from xembody.normalize.steps import steps_from_joints

    where = source.where
    cols = source.joint_positions
    if source.joint_names is None:
        if cols.shape[1] != config.dof:
            raise RecordingError(
                f"{where}, field 'joint_positions': {cols.shape[1]} unnamed columns, robot "
                f"{config.name!r} has {config.dof} joints {list(config.joint_names)} (name the "
                "columns to select joints from a wider vector)"
            )
        index = list(range(config.dof))
    else:
        index = match_joints(config.joint_names, source.joint_names, where)
    q = cols[:, index]
    qd = None if source.joint_velocities is None else source.joint_velocities[:, index]
    gq = _gripper_state(config, source, cols)
    t = source_times(source, fps)
    steps = t.shape[0]
    sample = np.arange(steps)
    rate = config.control_hz
    final_q = final_gq = None
    if on_grid(t, rate):
        t_new = np.arange(steps, dtype=np.float64) / rate
        final_q, final_gq = _final_pose(config, source, index)
    else:  # resampled: the final pose (off the new grid) is dropped, executed_episode's rule
        from xembody.normalize.resample import resample
        from xembody.normalize.state import tcp_poses
        from xembody.robots.transforms import matrix_to_quat_xyzw

        poses = tcp_poses(config, q)
        # the sample index rides along as a held "gripper" column: it picks the held rows of
        # every other field (gripper, images, actions, ...) with the resampler's own hold rule
        traj = resample(
            t,
            poses[:, :3, 3],
            matrix_to_quat_xyzw(poses[:, :3, :3]),
            sample.astype(np.float64),
            rate,
            joint_positions=q,
        )
        sample = np.rint(traj.gripper).astype(np.int64)
        assert traj.joint_positions is not None  # passed in above
        q = traj.joint_positions
        qd = None if qd is None else qd[sample]
        gq = gq[sample]
        t_new = np.arange(len(traj), dtype=np.float64) / rate
    steps = q.shape[0]
    if qd is None:
        qd = np.gradient(q, t_new, axis=0) if steps > 1 else np.zeros_like(q)
    if source.gripper_command is not None:
        g_cmd = np.asarray(source.gripper_command[sample], dtype=np.float64)
    else:
        reached = qpos_to_opening(config.gripper, gq) if gq.shape[1] else np.zeros(steps)
        g_cmd = np.concatenate([reached[1:], reached[-1:]])
    # the builder's own function: the common action is what xdemo will store
    common = steps_from_joints(
        config, q, gq, g_cmd, final_q=final_q, final_gripper_qpos=final_gq
    ).scaled.scaled
    common[:, 6] = g_cmd  # unclipped: the recording checks refuse an opening outside [0, 1]
    if source.actions is not None:
        raw_action = source.actions[sample]
    else:
        raw_action = np.concatenate([np.concatenate([q[1:], q[-1:]]), g_cmd[:, None]], axis=1)
    reward = np.zeros(steps) if source.reward is None else source.reward[sample]
    objects = np.zeros((steps, 0)) if source.object_state is None else source.object_state[sample]
    success, terminated = outcome(reward, source.success, source.terminated)
    meta = EpisodeMeta.for_robot(
        config,
        task=task,
        session=session,
        episode_id=episode_id,
        instruction=instruction,
        success=success,
        terminated=terminated,
        expert=expert,
        start=start,
    )
    return Episode(
        meta=meta,
        joint_positions=q,
        joint_velocities=qd,
        gripper_qpos=gq,
        raw_action=raw_action,
        common_action=common,
        timestamps=t_new,
        reward=reward,
        object_state=objects,
        images={cam: frames[sample] for cam, frames in source.images.items()},
        final_joint_positions=final_q,
        final_gripper_qpos=final_gq,
        final_object_state=(
            source.final_object_state
            if final_q is not None
            and source.final_object_state is not None
            and source.final_object_state.shape[0] == objects.shape[1]
            else None
        ),
        source=where,
    )


def _final_pose(
    config: RobotConfig, source: SourceEpisode, index: list[int]
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``(final_q  # (dof,), final_gripper_qpos  # (G,))`` of ``source``, or ``(None, None)``
    when it does not have the pose its last action reached (or not its gripper)."""
    if source.final_joint_positions is None:
        return None, None
    cols = source.final_joint_positions[None]
    width = None if source.final_gripper_width is None else np.array([source.final_gripper_width])
    grip_qpos = None if source.final_gripper_qpos is None else source.final_gripper_qpos[None]
    try:
        gq = _gripper_state(config, source, cols, (grip_qpos, width))
    except RecordingError:
        return None, None
    return cols[0, index], gq[0]


__all__ = ["GRID_TOLERANCE", "match_joints", "on_grid", "outcome", "source_times", "to_native"]
