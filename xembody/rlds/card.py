"""The generated dataset card (``DATASET_CARD.md``), in the sections of Datasheets for Datasets."""

from __future__ import annotations

from collections.abc import Mapping

from xembody._version import __version__
from xembody.rlds.plan import BuildPlan
from xembody.rlds.splits import MINI_EPISODES

DESCRIPTION = """\
xembody demonstrations from several robot arms in one representation: an 8-D TCP state
[x, y, z, qx, qy, qz, qw, gripper_width] from URDF forward kinematics and a scaled 7-D SE(3)
delta action [dx, dy, dz, droll, dpitch, dyaw, gripper] in each robot's canonical base frame,
beside the native joint state and command (float32). One config per embodiment and `all` (pooled).
"""

MIGRATION_3_0_0 = """\
Version 3.0.0 (from 2.0.0), breaking:

- **No placeholder action.** Every step's `action` is the motion executed from its observation.
  The last step's is the motion to the pose its action reached, stored as
  `episode_metadata/final_state` (8-D state), `episode_metadata/final_joint_state` (joints,
  padded like `observation/joint_state`) and `episode_metadata/final_object_state`; 2.0.0 stored zero motion there (there was no next
  pose), and Octo, OpenVLA and LeRobot read it as a training target. Recordings from `xembody
  collect` keep the pose the last action reached (recording format 2, `final/`). A recording or
  ingested source without it stores its first T-1 steps: observation T-1 becomes the final pose
  and the dropped step's reward is added to step T-2's (the episode return is kept); `is_last`
  and `is_terminal` move with it. Statistics change with it (no zero-motion rows).
  Rebuild from the recordings; a 2.0.0 build keeps its version directory.
- **End-effector-only episodes.** `episode_metadata/has_joint_state` (new): false for an episode
  ingested through an embodiment card from data without joints (`xembody ingest --card`); its
  `observation/joint_state` is zeros, not a measurement (in `xdemo/all` its `joint_state_mask`
  is all false), and its state is the card-converted pose. True for every other episode.
"""

MIGRATION_2_0_0 = """\
Version 2.0.0 (from 1.0.0), breaking:

- **State quaternion sign.** The sign is now chosen so that `q . q_ref >= 0` with
  `q_ref = [1, 0, 0, 0]` (xyzw; gripper pointing down, 180 deg about canonical x), instead of
  `qw >= 0`. `qw >= 0` put the sign boundary exactly at the gripper-down working pose, so the
  stored quaternion jumped between about (+1, 0, 0, 0) and (-1, 0, 0, 0) for nearly the same
  rotation and every consumer normalizing the state saw a bimodal `qx`. The boundary now lies
  180 deg away from every working pose. Same rotations, possibly opposite signs: recompute
  anything derived from 1.0.0 state quaternions.
- **Start pose.** `episode_metadata/start` records how the robot was placed at reset:
  `canonical` (IK to the task's start TCP pose, the same for every arm) or `native`
  (robosuite's initial joints).
- **Consumers (Octo, OpenVLA, LeRobot).** `split="all"` holds each episode once: `mini` and
  `test_<robot>` are no longer copied splits but views: a slice of train and a filter of test
  by `episode_metadata/embodiment` (see "Splits").
  `dataset_statistics.json` is in the Octo/OpenVLA layout (top-level `action` / `proprio`,
  `mask` = dimensions to normalize); xembody's per-embodiment statistics moved to
  `xembody_statistics.json` (the commanded dimensions are `commanded_mask`). Every step feature
  is float32 or an image (`joint_state`, `raw_action`, `object_state`, `timestamp` were float64
  bytes that dlimp cannot decode); `raw_action` / `object_state` are zero-padded to 16 / 28
  columns. A dataset recorded without cameras has no image features.
"""

_DIMS = ("dx", "dy", "dz", "droll", "dpitch", "dyaw", "gripper")


def _table(rows: list[list[str]]) -> str:
    head, *body = rows
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in body]
    return "\n".join(lines)


def dataset_card(
    plan: BuildPlan,
    config_name: str,
    image_size: tuple[int, int],
    split_sizes: dict[str, int],
    *,
    cameras: tuple[str, ...] = ("image", "wrist_image"),
    views: Mapping[str, Mapping[str, str]] | None = None,
) -> str:
    """Markdown text of the card for one built config."""
    from xembody.rlds.version import XDEMO_VERSION

    counts = plan.counts()
    rows = [["embodiment", "task", "episodes", "successes", "success rate", "steps"]]
    for (robot, task), c in counts.items():
        rate = c["successes"] / c["episodes"] if c["episodes"] else 0.0
        rows.append(
            [robot, task, str(c["episodes"]), str(c["successes"]), f"{rate:.1%}", str(c["steps"])]
        )
    split_rows = [["split", "episodes"]] + [[k, str(v)] for k, v in sorted(split_sizes.items())]
    view_rows = [["view", "TFDS split", "filter"]] + [
        [k, f"`{v['split']}`", f"`episode_metadata/embodiment == {v['embodiment']!r}`"]
        if "embodiment" in v
        else [k, f"`{v['split']}`", "none"]
        for k, v in sorted((views or {}).items())
    ]
    views_text = _table(view_rows) if views else "None (no train episodes, or no test episodes)."
    starts = sorted({ep.start for ep in plan.episodes.values()})
    camera_text = (
        f"`{'`, `'.join(cameras)}`, {image_size[0]}x{image_size[1]} uint8, upright"
        if cameras
        else "none: this build was recorded without cameras and has no image features"
    )
    stats_text = "No train episodes: no statistics."
    if plan.statistics is not None:
        s = plan.statistics.to_dict()
        stat_rows = [["set", "dim", "mean", "std", "min", "max", "q01", "q99"]]
        sets = [(name, s["embodiments"][name]) for name in sorted(s["embodiments"])]
        sets.append(("pooled", s["all"]))
        for name, entry in sets:
            a = entry["action"]
            for d, dim in enumerate(_DIMS):
                stat_rows.append(
                    [name, dim]
                    + [f"{a[k][d]:+.4f}" for k in ("mean", "std", "min", "max", "q01", "q99")]
                )
        stats_text = (
            "From `xembody_statistics.json`: stored (scaled) action over the train split, all "
            "steps "
            f"({s['all']['num_transitions']} transitions, {s['all']['num_trajectories']} "
            "trajectories):\n\n" + _table(stat_rows)
        )
    instructions: dict[str, set[str]] = {}
    for ep in plan.episodes.values():
        instructions.setdefault(ep.task, set()).add(ep.instruction)
    language = "\n".join(
        f"- `{task}`: "
        + " / ".join(f'"{i}"' for i in sorted(v))
        + ("" if len(v) == 1 else " (**more than one instruction for this task**)")
        for task, v in sorted(instructions.items())
    )
    clipped = ", ".join(f"{d}={n}" for d, n in zip(_DIMS, plan.clipped_count.tolist(), strict=True))
    quarantine = "\n".join(
        f"- `{q.file_path}` episode {q.episode_id}: {'; '.join(q.reasons)}" for q in plan.quarantine
    )
    return f"""# xdemo/{config_name} — dataset card

Version {XDEMO_VERSION}, built by xembody {__version__}. Embodiments: {", ".join(plan.embodiments)}.
Start modes: {", ".join(starts)} (`episode_metadata/start`).

{MIGRATION_3_0_0}
{MIGRATION_2_0_0}
## Motivation

Demonstrations recorded on different robot arms are not comparable as recorded: joint spaces,
base frames, tool frames, gripper conventions and command spaces differ. `xdemo` stores every
robot's episodes in one representation so that they can be pooled and compared, and so that a
diagnostic can measure whether pooling robots helps or hurts a policy.

## Composition

Each example is one episode (RLDS): `steps` with `observation/{{image, wrist_image, state,
joint_state, object_state, timestamp}}` (`joint_state_mask` in `all`), `action`, `raw_action`,
`reward`, `discount`, `is_first`, `is_last`, `is_terminal`, `language_instruction`, and
`episode_metadata/{{embodiment, task, success, terminated, episode_id, session_id, file_path,
start, dof, raw_action_dim, object_state_dim, action_mask, has_image, has_wrist_image,
has_joint_state}}`.
Cameras: {camera_text}. Every float step feature is float32.

{_table(rows)}

Splits (by collection session, never by episode; `split="all"` holds each episode once):

{_table(split_rows)}

Views (subsets of the splits above, never copies; `split="all"` does not count them twice):

{views_text}

Language instructions (one canonical instruction per task, identical on every robot):

{language}

## Collection process

Episodes were recorded as native xembody recordings (`<robot>/<task>/session_<k>.h5`, one per
session: joint positions and velocities, native gripper joints, the native command, the commanded
common action, timestamps, rewards, object state, camera frames and simulator state) by scripted
experts. Step t holds the observation at t and the action taken at t.

## Preprocessing

- `state[t] = [p_t, quat_xyzw(R_t), width_t]` with `T_t = [R_t, p_t] =
  T_canonical_urdfbase · FK(q_t) · T_ee_tcp` (`xembody.robots.kinematics`, float64 numpy) and
  `width_t` the finger-pad gap (URDF FK of every gripper joint for grippers with registry
  `gripper.pads`, else the linear map of the first joint); quaternion sign `q . q_ref >= 0`,
  `q_ref = [1, 0, 0, 0]` xyzw (gripper down).
- `raw[t] = [p_(t+1) - p_t, rpy(R_(t+1) · R_t^T), g_t]` (rpy: extrinsic x-y-z), with `g_t` the
  commanded gripper opening (1 = open, 0 = closed; opening = gap / 0.08 m on every gripper) of
  the recording, and pose T the one the last action reached (`episode_metadata/final_state`):
  every action is the motion executed from its observation. Motion is recomputed from the
  joints; the recorded common action is not copied. A recording without the pose after its last
  action stores its first T-1 steps (observation T-1 is the final pose; the dropped step's
  reward is added to the last stored step's).
- `action = clip(raw / [0.05, 0.05, 0.05, 0.5, 0.5, 0.5, 1], -1, 1)`, gripper in [0, 1]. Entries
  clipped per dimension: {clipped}.
- `joint_state`, `raw_action`, `object_state` and `timestamp` are the recorded values rounded
  to float32 (relative error <= 6e-8; the float64 originals stay in the recordings).
  `raw_action` / `object_state` are zero-padded to 16 / 28 columns. Images are resized
  bilinearly.
- Episodes failing a check (unreadable, NaN, length mismatch, joint limits exceeded by more than
  0.01 rad, wrong joint names, control rate differing from the registry, gripper command outside
  [0, 1], fewer than 2 steps) are left out and listed in `quarantine.json`
  ({len(plan.quarantine)} here).
- Splits: each session `s = <robot>/<task>/session_<k>` gets `u = sha256(s)[:64 bits] / 2^64`;
  u < 0.85 train, < 0.95 val, else test. If a robot has no train session its smallest-u session
  moves to train; with 3+ sessions an empty test, then val, split takes the largest-u session
  of the bigger of train and val. `test_<robot>` (a view in `all`) are a robot's test sessions;
  `mini` (a view) is the shortest prefix of train, in the order TFDS stored it, that holds
  {MINI_EPISODES} episodes of every (embodiment, task).

## Action statistics

{stats_text}

## Uses

Training and evaluating policies on one embodiment or pooled across embodiments in the common
action space; comparing demonstrations across robots. `dataset_statistics.json` (train split)
can be passed as it is to Octo's and OpenVLA's `make_dataset_from_rlds(dataset_statistics=...)`
(`mask`: normalize the six motion dimensions, not the gripper); `xembody_statistics.json` has
per-embodiment and pooled statistics. Recipes: `docs/consumers.md`; `xembody.rlds.oxe` has the
dataset config, `standardize_fn` and `unscale_action`.

## Limitations

- Simulated (robosuite / MuJoCo) scripted demonstrations, not human teleoperation.
- The common action describes TCP motion; robots with fewer than 6 controllable DoF cannot follow
  every action. Fixed bounds clip motions above 5 cm or 0.5 rad per step.
- Statistics cover the train split only.
- In a build with cameras, a robot without an eye-in-hand camera has a zero `wrist_image`
  (`has_wrist_image` false), which Octo's pad mask cannot tell from a real frame.
- The final pose (`episode_metadata/final_state`) has no camera frame and no step of its own.

## Quarantined episodes

{quarantine or "None."}
"""


#: Migration notes by version, newest first (the card prints them all).
MIGRATION_NOTES: dict[str, str] = {"3.0.0": MIGRATION_3_0_0, "2.0.0": MIGRATION_2_0_0}

__all__ = ["DESCRIPTION", "MIGRATION_NOTES", "dataset_card"]
