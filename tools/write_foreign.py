"""Write one robot's native recordings as a foreign dataset, for the end-to-end audit experiment.

Issue 32's "reason it exists": one robot's data in a foreign convention, the other kept as xdemo.
This reads ``<raw>/<robot>/<task>/session_*.h5`` (``xembody collect``), takes each episode's
canonical TCP poses (URDF FK of the joints), finger gap and commanded opening, keeps every
``--every``-th step (20 Hz -> 10 Hz with 2) and writes them with
:func:`xembody.normalize.conventions.to_foreign` in :data:`FOREIGN`:

- the gripper action inverted (1 = closed, 0 = open);
- the rotation delta as intrinsic z-y-x Euler angles in degrees, unscaled;
- the translation and rotation deltas in the tool frame (``R[t]^T ...``);
- 10 Hz;
- the state as xyz + xyzw quaternion + finger gap (m), the translation scaled as xdemo's
  (0.05 m = 1.0), so that only the four conventions above differ from xdemo's.

No joints are written (the end-effector-only case of public datasets). The layout is the plain
HDF5 one ``xembody ingest`` and ``xembody audit`` read: ``<out>/episodes.h5`` with one group per
episode holding ``state (T, 8)``, ``actions (T, 7)``, ``object_state (T, K)``, ``reward (T,)``
(1.0 on the last step of a successful episode) and ``timestamps (T,)``.

It also writes ``<out>/naive_card.json``: the card of a user who takes the data at face value,
as if it were in the common (xdemo) convention at the robot's rate: xdemo's conventions with the
keys pointed at these fields and no timestamps. ``xembody ingest --card naive_card.json`` is the
naive pooling of the experiment.

    python tools/write_foreign.py --raw out/e2e/raw --robot ur5e --task Lift --out out/e2e/foreign
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from xembody.normalize.conventions import (
    ActionConventions,
    CommonEpisode,
    Conventions,
    GripperEncoding,
    Scaling,
    to_foreign,
)

#: The foreign convention of the experiment (module docstring), at ``rate`` Hz.
FOREIGN = Conventions(
    action=ActionConventions(
        frame="tool",
        translation_scaling=Scaling.fixed(0.05),
        rotation="euler_zyx_intrinsic",
        rotation_unit="deg",
        gripper=GripperEncoding(6, (0.0, 1.0), "closed_high"),
    ),
    control_hz=10.0,
)
KEYS = {"state": "state", "action": "actions", "object_state": "object_state", "time": "timestamps"}


def foreign_episodes(raw: Path, robot: str, task: str, every: int) -> list[dict[str, np.ndarray]]:
    """Every episode of ``robot``/``task`` under ``raw`` in :data:`FOREIGN` (module docstring)."""
    from xembody.collect.recording import list_recordings, read_header, read_recording
    from xembody.normalize.state import gripper_widths, tcp_poses
    from xembody.robots.registry import load_registry

    config = load_registry()[robot]
    conventions = replace(FOREIGN, control_hz=config.control_hz / every)
    out = []
    for path in list_recordings(raw):
        header = read_header(path)
        if header.robot != robot or header.task != task:
            continue
        for episode in read_recording(path, images=False, sim=False):
            keep = np.arange(0, episode.num_steps, every)
            poses = tcp_poses(config, episode.joint_positions)[keep]
            width = gripper_widths(config, episode.gripper_qpos, (episode.num_steps,))[keep]
            opening = episode.common_action[keep, 6]
            t = episode.timestamps[keep]
            common = CommonEpisode(poses, width, opening, None, t)
            foreign = to_foreign(conventions, common)
            reward = np.zeros(len(keep))  # RLDS style: 1.0 on the last step of a success
            reward[-1] = float(episode.meta.success)
            out.append(
                {
                    KEYS["state"]: foreign.state,
                    KEYS["action"]: foreign.action,
                    KEYS["object_state"]: episode.object_state[keep],
                    "reward": reward,
                    KEYS["time"]: t,
                }
            )
    if not out:
        raise SystemExit(f"{raw}: no recordings of {robot}/{task}")
    return out


def write_episodes(path: Path, episodes: list[dict[str, np.ndarray]]) -> Path:
    """The plain HDF5 layout: ``path/episodes.h5``, one group ``episode_<i>`` per episode."""
    import h5py

    path.mkdir(parents=True, exist_ok=True)
    target = path / "episodes.h5"
    tmp = target.with_name(target.name + ".tmp")
    with h5py.File(tmp, "w") as f:
        for i, ep in enumerate(episodes):
            group = f.create_group(f"episode_{i}")
            for key, value in ep.items():
                group.create_dataset(key, data=np.asarray(value, np.float64))
    tmp.replace(target)
    return target


def naive_card(robot: str, path: Path) -> Path:
    """The face-value card (module docstring)."""
    from xembody.normalize.card import CardKeys, write_card, xdemo_card
    from xembody.robots.registry import load_registry

    card = xdemo_card([load_registry()[robot]], f"naive/{robot}", cameras=())
    keys = CardKeys(
        state=(KEYS["state"],), action=(KEYS["action"],), object_state=KEYS["object_state"]
    )
    return write_card(replace(card, keys=keys, description="the foreign data at face value"), path)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--raw", type=Path, required=True)
    parser.add_argument("--robot", required=True)
    parser.add_argument("--task", default="Lift")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--every", type=int, default=2, help="keep every N-th step (2: 10 Hz)")
    args = parser.parse_args()
    episodes = foreign_episodes(args.raw, args.robot, args.task, args.every)
    target = write_episodes(args.out, episodes)
    card = naive_card(args.robot, args.out / "naive_card.json")
    steps = sum(len(e["actions"]) for e in episodes)
    print(f"wrote {len(episodes)} episodes ({steps} steps) to {target}; naive card {card}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
