"""What every check reads: the loaded episodes, their robot configs, and FK-derived arrays.

Derived once per embodiment (one batched FK call): ``fk[episode_id]  # (T, 4, 4)``, the canonical
TCP poses by URDF forward kinematics of the stored ``observation/joint_state`` (first ``dof``
columns), and ``recomputed[episode_id]  # (T, 7)``, the raw (unscaled, unclipped) action implied by
those poses (docs/conventions.md formulas; the gripper dimension is the stored commanded opening, which
joint positions cannot reproduce). The last step's motion is the one to ``final_fk[episode_id]``,
the FK of ``episode_metadata/final_joint_state`` (xdemo >= 3.0.0); an episode without it (an
older build) has zero motion there, what those builds stored. Episodes of robots missing from
the registry, with non-finite joints, or without joint state (end-effector only:
``episode_metadata/has_joint_state`` false), have none of these; the checks that need the joints
report those episodes as ``n/a`` (:func:`without_joints`), never as passed.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np

from xembody.normalize.scaling import ActionScaler
from xembody.normalize.state import STATE_DIMS
from xembody.robots.config import ACTION_DIMS, RobotConfig
from xembody.validate.episodes import EpisodeData, LoadedDataset
from xembody.validate.report import Finding

#: Per-dimension bounds of the stored action (docs/conventions.md, "7-D action"): scaled = raw / bound.
ACTION_BOUNDS = ActionScaler().bounds


@dataclass(frozen=True, eq=False)
class Context:
    """Input of every check (see the module docstring)."""

    data: LoadedDataset
    configs: Mapping[str, RobotConfig]
    episodes: Mapping[str, tuple[EpisodeData, ...]]
    fk: Mapping[str, np.ndarray] = field(default_factory=dict)
    recomputed: Mapping[str, np.ndarray] = field(default_factory=dict)
    final_fk: Mapping[str, np.ndarray] = field(default_factory=dict)

    @property
    def embodiments(self) -> tuple[str, ...]:
        return tuple(self.episodes)

    def action_mask(self, embodiment: str) -> np.ndarray:
        """``(7,) bool``: the action dimensions ``embodiment`` commands.

        The dataset's ``episode_metadata/action_mask`` where stored, else the registry's (all
        dimensions if the robot is unknown).
        """
        for ep in self.episodes.get(embodiment, ()):
            stored = ep.metadata.get("action_mask")
            if stored is not None and np.size(stored) == 7:
                return np.asarray(stored, dtype=bool).reshape(7)
        config = self.configs.get(embodiment)
        return np.array(config.action_mask if config is not None else (True,) * 7, dtype=bool)

    def registered(self) -> Iterator[tuple[str, tuple[EpisodeData, ...], RobotConfig]]:
        """``(name, episodes, config)`` of each embodiment found in the registry (checks that
        need a robot's limits, workspace or gripper skip the others; ``structure.metadata``
        names them)."""
        for name, episodes in self.episodes.items():
            config = self.configs.get(name)
            if config is not None:
                yield name, episodes, config

    def dof(self, embodiment: str) -> int | None:
        config = self.configs.get(embodiment)
        return config.dof if config is not None else None


def has_joint_state(ep: EpisodeData) -> bool:
    """False for an end-effector-only episode (no ``joint_state``, or metadata saying so)."""
    flag = ep.metadata.get("has_joint_state")
    return ep.joint_state is not None and (flag is None or bool(flag))


def without_joints(ctx: Context, check_id: str) -> list[Finding]:
    """``n/a`` findings of ``check_id``: per embodiment, the episodes without joint state (a check
    that needs the joints says it did not look at them, rather than passing them)."""
    findings = []
    for name, episodes in ctx.episodes.items():
        missing = [ep for ep in episodes if not has_joint_state(ep)]
        if missing:
            summary = (
                f"not applicable to {len(missing)} of {len(episodes)} episode(s): no joint state "
                f"(end-effector only, e.g. {missing[0].episode_id}); not checked"
            )
            findings.append(Finding(check_id, name, "n/a", summary, len(missing)))
    return findings


def arm_joints(ep: EpisodeData, dof: int) -> np.ndarray | None:
    """``q  # (T, dof)`` of ``ep`` (padding dropped), or None when absent or too narrow."""
    if not has_joint_state(ep):
        return None
    assert ep.joint_state is not None  # has_joint_state
    if ep.joint_state.ndim != 2 or ep.joint_state.shape[1] < dof:
        return None
    return np.asarray(ep.joint_state[:, :dof], dtype=np.float64)


def recompute_raw(
    T_fk: np.ndarray, gripper: np.ndarray, T_final: np.ndarray | None = None
) -> np.ndarray:
    """Raw actions ``(T, 7)`` from TCP poses ``(T, 4, 4)``, stored openings ``(T,)`` and the pose
    the last action reached ``T_final  # (4, 4)`` (None: the last step's motion is zero)."""
    from xembody.normalize.actions import actions_from_poses

    steps = T_fk.shape[0]
    g = np.clip(np.nan_to_num(np.asarray(gripper, dtype=np.float64), nan=0.0), 0.0, 1.0)
    raw = np.zeros((steps, 7), dtype=np.float64)
    if T_final is not None:
        poses = np.concatenate([T_fk, np.asarray(T_final)[None]])
        raw[:] = actions_from_poses(poses, np.concatenate([g, g[-1:]]), rotation="rpy")
    elif steps > 1:
        raw[:-1] = actions_from_poses(T_fk, g, rotation="rpy")
    raw[-1, 6] = g[-1]
    return raw


def final_joints(ep: EpisodeData, dof: int) -> np.ndarray | None:
    """``(dof,)``: the joints the last action reached (``episode_metadata/final_joint_state``),
    or None when the episode does not carry them (or they are not finite)."""
    value = ep.metadata.get("final_joint_state")
    if value is None:
        return None
    q = np.asarray(value, dtype=np.float64).reshape(-1)
    if q.shape[0] < dof or not np.all(np.isfinite(q[:dof])):
        return None
    return q[:dof]


def make_context(data: LoadedDataset, configs: Mapping[str, RobotConfig]) -> Context:
    """Group ``data`` by embodiment and run FK for every episode of a registered robot."""
    from xembody.robots.kinematics import kinematics_for

    grouped = {k: tuple(v) for k, v in data.by_embodiment().items()}
    fk: dict[str, np.ndarray] = {}
    recomputed: dict[str, np.ndarray] = {}
    final_fk: dict[str, np.ndarray] = {}
    for name, episodes in grouped.items():
        config = configs.get(name)
        if config is None:
            continue
        usable = []
        for ep in episodes:
            q = arm_joints(ep, config.dof)
            if q is not None and q.shape[0] > 0 and np.all(np.isfinite(q)):
                usable.append((ep, q))
        if not usable:
            continue
        finals = {ep.episode_id: final_joints(ep, config.dof) for ep, _ in usable}
        rows = [q for _, q in usable] + [f[None] for f in finals.values() if f is not None]
        T_all = kinematics_for(config).fk(np.concatenate(rows))  # (sum T + finals, 4, 4)
        start = 0
        for ep, q in usable:
            T_ep = T_all[start : start + q.shape[0]]
            start += q.shape[0]
            fk[ep.episode_id] = T_ep
        for episode_id, final in finals.items():
            if final is not None:
                final_fk[episode_id] = T_all[start]
                start += 1
        for ep, q in usable:
            if ep.action is not None and ep.action.shape == (q.shape[0], 7):
                recomputed[ep.episode_id] = recompute_raw(
                    fk[ep.episode_id], ep.action[:, 6], final_fk.get(ep.episode_id)
                )
    return Context(
        data=data,
        configs=dict(configs),
        episodes=grouped,
        fk=fk,
        recomputed=recomputed,
        final_fk=final_fk,
    )


__all__ = [
    "ACTION_BOUNDS",
    "ACTION_DIMS",
    "STATE_DIMS",
    "Context",
    "arm_joints",
    "final_joints",
    "has_joint_state",
    "make_context",
    "recompute_raw",
    "without_joints",
]
