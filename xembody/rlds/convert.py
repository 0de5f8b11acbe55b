"""One native episode -> one ``xdemo`` example, and the checks that quarantine an episode.

Formulas (also in the dataset card), for an episode of ``T`` steps:

- ``state[t] = [p_t, quat_xyzw(R_t), width_t]`` with ``T_t = [R_t, p_t]`` the TCP pose from URDF
  forward kinematics of ``joint_positions[t]`` (``xembody.normalize.state.tcp_poses``: the float64
  numpy FK of ``xembody.robots.kinematics``) and ``width_t`` the finger gap from
  ``gripper_qpos[t]``; the quaternion's sign is chosen so that ``q . q_ref >= 0`` with ``q_ref =
  xembody.normalize.rotations.Q_REF_XYZW`` (gripper down).
- ``raw[t] = [p_{t+1} - p_t, rpy(R_{t+1} R_t^T), g_t]`` where ``g_t`` is the *commanded*
  gripper opening ``common_action[t, 6]`` (1 = open) of the recording (the reached opening
  under-states a close command on a grasped object); motion is recomputed from the joints, never
  copied from the recorded ``common_action``. Pose ``T`` is the one the last action reached (the
  recording's ``final/``, stored as ``episode_metadata/final_state`` and ``final_joint_state``):
  every stored action is the motion executed from its observation.
- an episode without ``final/`` (a format 1 recording, an ingested source with no pose after its
  last action) stores its first ``T - 1`` steps, observation ``T - 1`` being the final pose
  (:func:`xembody.collect.recording.executed_episode`; the dropped step's reward is added to the
  last stored one).
- ``action[t] = clip(raw[t] / [0.05, 0.05, 0.05, 0.5, 0.5, 0.5, 1], -1, 1)`` (gripper in [0, 1]).

End-effector-only episodes (a recording's ``state``, no joints; ingested through an embodiment
card) keep their recorded ``state`` and ``common_action`` (scaled by the bounds above, clipped
here); ``observation/joint_state`` is zeros and ``episode_metadata/has_joint_state`` false (in
``xdemo/all`` also ``joint_state_mask``).

Stored precision: every float step feature is float32 (:mod:`xembody.rlds.features`);
``raw_action`` and ``object_state`` are zero-padded to fixed widths.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from xembody.collect.checks import JOINT_LIMIT_TOLERANCE, MIN_STEPS, check_episode
from xembody.collect.recording import Episode, executed_episode, read_episode
from xembody.errors import XEmbodyError
from xembody.rlds.features import CAMERAS, OBJECT_STATE_DIM, RAW_ACTION_DIM
from xembody.robots.config import RobotConfig

WRIST_CAMERA_HINTS = ("eye_in_hand", "wrist")
THIRD_PERSON_PREFERENCE = ("image", "agentview", "frontview", "birdview")


def wrist_camera(images: Mapping[str, Any]) -> str | None:
    """The eye-in-hand camera's name among ``images`` (by name), or None."""
    for name in sorted(images):
        if any(h in name for h in WRIST_CAMERA_HINTS):
            return name
    return None


def third_person_camera(images: Mapping[str, Any]) -> str | None:
    """The third-person camera: ``image`` or ``agentview`` (then frontview, birdview), else another."""
    wrist = wrist_camera(images)
    for name in THIRD_PERSON_PREFERENCE:
        if name in images:
            return name
    others = sorted(n for n in images if n != wrist)
    return others[0] if others else None


def check_widths(episode: Episode) -> list[str]:
    """Reasons the episode's ``raw_action`` / ``object_state`` do not fit the stored widths."""
    problems = []
    for name, value, limit in (
        ("raw_action", episode.raw_action, RAW_ACTION_DIM),
        ("object_state", episode.object_state, OBJECT_STATE_DIM),
    ):
        width = int(value.shape[1]) if value.ndim == 2 else 0
        if width > limit:
            problems.append(f"{name}: {width} columns, xdemo stores at most {limit}")
    return problems


@dataclass(frozen=True, eq=False)
class ConvertedEpisode:
    """The numeric part of one example (no images).

    ``state  # (T, 8) f32``, ``action  # (T, 7) f32`` scaled, ``clipped_count``/``outlier_count
    # (7,)`` from the scaler, ``final_state  # (8,) f32`` the state the last action reached
    (``T``: the steps of :func:`~xembody.collect.recording.executed_episode`).
    """

    state: np.ndarray
    action: np.ndarray
    clipped_count: np.ndarray
    outlier_count: np.ndarray
    final_state: np.ndarray


def convert_numeric(
    config: RobotConfig, episode: Episode, rotation: str = "rpy"
) -> ConvertedEpisode:
    """State and scaled action of ``episode``'s stored steps (:func:`executed_episode`) by the
    module's formulas.

    :func:`xembody.normalize.steps.steps_from_joints` (the one joints -> stored steps function).
    """
    from xembody.normalize.steps import steps_from_joints

    episode = executed_episode(episode)
    if episode.state is not None:
        return _convert_recorded(episode, rotation)
    # the commanded opening (common_action[:, 6]), not the reached one
    steps = steps_from_joints(
        config,
        episode.joint_positions,
        episode.gripper_qpos,
        episode.common_action[:, 6],
        rotation,
        final_q=episode.final_joint_positions,
        final_gripper_qpos=episode.final_gripper_qpos,
    )
    assert steps.final_state is not None  # executed_episode: always a final pose
    return ConvertedEpisode(
        state=np.asarray(steps.state, dtype=np.float32),
        action=np.asarray(steps.scaled.scaled, dtype=np.float32),
        clipped_count=steps.scaled.clipped_count,
        outlier_count=steps.scaled.outlier_count,
        final_state=np.asarray(steps.final_state, dtype=np.float32),
    )


def _convert_recorded(episode: Episode, rotation: str) -> ConvertedEpisode:
    """An end-effector-only episode: its recorded state, its recorded action clipped."""
    from xembody.normalize.scaling import ActionScaler

    scaler = ActionScaler(rotation=rotation)
    scaled = scaler.scale(episode.common_action * scaler.bounds)
    assert episode.state is not None  # the caller's test
    if episode.final_state is None:
        raise XEmbodyError(
            f"{meta_where(episode)}, field 'final/state': an end-effector-only episode with "
            "final/ needs the state its last action reached"
        )
    return ConvertedEpisode(
        state=np.asarray(episode.state, dtype=np.float32),
        action=np.asarray(scaled.scaled, dtype=np.float32),
        clipped_count=scaled.clipped_count,
        outlier_count=scaled.outlier_count,
        final_state=np.asarray(episode.final_state, dtype=np.float32),
    )


def resize_frames(frames: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``(T, H, W, 3) uint8`` frames resized to ``size = (H', W')`` (bilinear, PIL)."""
    if frames.shape[1:3] == tuple(size):
        return frames
    from PIL import Image

    height, width = size
    return np.stack(
        [
            np.asarray(Image.fromarray(f).resize((width, height), Image.Resampling.BILINEAR))
            for f in frames
        ]
    ).astype(np.uint8)


#: zlib level of the stored PNGs: 1 writes faster than PIL's default 6 at a somewhat larger
#: size; PNG is lossless at every level, so the decoded images are the same.
PNG_COMPRESSION = 1


def encode_png(frames: Any, compression: int = PNG_COMPRESSION) -> list[bytes]:
    """Lossless PNG bytes of each ``(H, W, 3) uint8`` frame (OpenCV, PIL if OpenCV is missing).

    TFDS stores such bytes as they are (``tfds.features.Image(encoding_format="png")``).
    """
    try:
        import cv2
    except ImportError:  # pragma: no cover - opencv comes with robosuite
        return _encode_png_pil(frames, compression)
    params = [cv2.IMWRITE_PNG_COMPRESSION, int(compression)]
    rgb = np.ascontiguousarray(frames, dtype=np.uint8)  # (T, H, W, 3)
    if rgb.size == 0:
        return []
    # OpenCV's channel order, all frames as one tall image (SIMD; a [..., ::-1] copy is 10x slower)
    bgr = cv2.cvtColor(rgb.reshape(-1, *rgb.shape[2:]), cv2.COLOR_RGB2BGR).reshape(rgb.shape)
    out = []
    for frame in bgr:
        ok, buffer = cv2.imencode(".png", frame, params)
        if not ok:  # pragma: no cover - only on a malformed array
            raise XEmbodyError(f"PNG encoding failed for a frame of shape {frame.shape}")
        out.append(buffer.tobytes())
    return out


def _encode_png_pil(frames: Any, compression: int) -> list[bytes]:
    import io

    from PIL import Image

    out = []
    for frame in frames:
        buffer = io.BytesIO()
        Image.fromarray(frame).save(buffer, format="PNG", compress_level=int(compression))
        out.append(buffer.getvalue())
    return out


def check_flags(is_first: np.ndarray, is_last: np.ndarray, is_terminal: np.ndarray) -> list[str]:
    """Problems with the step flags of one episode (docs/conventions.md: first/last/terminal rules)."""
    problems = []
    steps = len(is_first)
    if steps == 0 or not is_first[0] or is_first[1:].any():
        problems.append("is_first: must be true on the first step only")
    if steps == 0 or not is_last[-1] or is_last[:-1].any():
        problems.append("is_last: must be true on the last step only")
    if is_terminal[:-1].any():
        problems.append("is_terminal: may only be true on the last step")
    return problems


def meta_where(episode: Episode) -> str:
    """``<file>, episode_<id>`` of ``episode`` for messages."""
    return f"{episode.source or '<memory>'}, episode_{episode.meta.episode_id}"


def _padded(values: np.ndarray, steps: int, width: int) -> np.ndarray:
    out = np.zeros((steps, width), dtype=np.float32)
    if values.ndim == 2 and values.shape[1]:
        out[:, : values.shape[1]] = values
    return out


def episode_example(
    config: RobotConfig,
    episode: Episode,
    numeric: ConvertedEpisode,
    *,
    image_size: tuple[int, int],
    joint_dim: int,
    pooled: bool,
    png: bool = False,
    cameras: tuple[str, ...] = CAMERAS,
) -> dict[str, Any]:
    """The TFDS example dict of one episode (images resized to ``image_size``).

    ``cameras``: the camera features of the build (none: no image feature is written).
    ``png=True`` encodes the images here (:func:`encode_png`, zlib level
    :data:`PNG_COMPRESSION`), also in worker processes, instead of leaving arrays for TFDS to
    encode (TensorFlow's ``encode_png``, level 6, about 3x slower); the decoded pixels are the same.
    A camera the episode lacks inside a build with cameras is zeros (``has_image`` /
    ``has_wrist_image`` false), its frame encoded once. ``episode``: as recorded; its stored
    steps are those of :func:`executed_episode`.
    """
    episode = executed_episode(episode)
    T = episode.num_steps
    if numeric.action.shape[0] != T:
        raise XEmbodyError(
            f"{meta_where(episode)}: {numeric.action.shape[0]} converted steps for {T} stored ones"
        )
    meta = episode.meta
    main_cam, wrist_cam = third_person_camera(episode.images), wrist_camera(episode.images)
    sources = {"image": main_cam, "wrist_image": wrist_cam}
    frames: dict[str, Any] = {}
    blank_png: bytes | None = None
    for camera in cameras:
        source = sources[camera]
        if source is not None:
            pixels = resize_frames(episode.images[source], image_size)
            frames[camera] = encode_png(pixels) if png else pixels
        elif png:
            if blank_png is None:
                blank_png = encode_png(np.zeros((1, *image_size, 3), dtype=np.uint8))[0]
            frames[camera] = [blank_png] * T
        else:
            frames[camera] = np.zeros((T, *image_size, 3), dtype=np.uint8)
    joint_state = np.zeros((T, joint_dim), dtype=np.float32)
    final_joint_state = np.zeros((joint_dim,), dtype=np.float32)
    if episode.has_joints:
        joint_state[:, : config.dof] = episode.joint_positions
        assert episode.final_joint_positions is not None  # executed_episode: a final pose
        final_joint_state[: config.dof] = episode.final_joint_positions
    # the objects after the last action; a source without them holds the last recorded ones
    objects_after = (
        episode.final_object_state
        if episode.final_object_state is not None
        else episode.object_state[-1]
    )
    final_object_state = _padded(np.reshape(objects_after, (1, -1)), 1, OBJECT_STATE_DIM)[0]
    raw_action = _padded(episode.raw_action, T, RAW_ACTION_DIM)
    object_state = _padded(episode.object_state, T, OBJECT_STATE_DIM)
    timestamps = np.asarray(episode.timestamps, dtype=np.float32)
    is_first = np.arange(T) == 0
    is_last = np.arange(T) == T - 1
    is_terminal = is_last & bool(meta.terminated)
    problems = check_flags(is_first, is_last, is_terminal)
    if problems:  # pragma: no cover - constructed above; kept as the documented invariant
        raise XEmbodyError(f"{meta.key}: {'; '.join(problems)}")
    mask = (np.arange(joint_dim) < config.dof) & episode.has_joints
    steps = []
    for t in range(T):
        observation: dict[str, Any] = {camera: frames[camera][t] for camera in cameras}
        observation.update(
            {
                "state": numeric.state[t],
                "joint_state": joint_state[t],
                "object_state": object_state[t],
                "timestamp": timestamps[t],
            }
        )
        if pooled:
            observation["joint_state_mask"] = mask
        steps.append(
            {
                "observation": observation,
                "action": numeric.action[t],
                "raw_action": raw_action[t],
                "reward": np.float32(episode.reward[t]),
                "discount": np.float32(1.0),
                "is_first": bool(is_first[t]),
                "is_last": bool(is_last[t]),
                "is_terminal": bool(is_terminal[t]),
                "language_instruction": meta.instruction,
            }
        )
    return {
        "steps": steps,
        "episode_metadata": {
            "embodiment": meta.robot,
            "task": meta.task,
            "success": meta.success,
            "terminated": meta.terminated,
            "episode_id": meta.key,
            "session_id": meta.session_id,
            "file_path": episode.source,
            "start": meta.start,
            "dof": np.int32(config.dof),
            "raw_action_dim": np.int32(episode.raw_action.shape[1]),
            "object_state_dim": np.int32(
                episode.object_state.shape[1] if episode.object_state.ndim == 2 else 0
            ),
            "action_mask": np.asarray(config.action_mask, dtype=np.bool_),
            "has_image": main_cam is not None,
            "has_wrist_image": wrist_cam is not None,
            "has_joint_state": episode.has_joints,
            "final_state": numeric.final_state,
            "final_joint_state": final_joint_state,
            "final_object_state": final_object_state,
        },
    }


def make_example(job: tuple[Any, ...], options: tuple[Any, ...]) -> tuple[str, dict[str, Any]]:
    """Second pass for one episode: read pixels, assemble ``(key, example)``.

    ``job = (key, file, episode_id, config, numeric)``, ``options = (image_size, joint_dim,
    pooled, png, cameras)``. Runs in worker processes and Beam workers too (no TensorFlow import
    here). ``key`` is what TFDS gets: the example's position in its split (shuffling is off).
    """
    key, path, episode_id, config, numeric = job
    image_size, joint_dim, pooled, png, cameras = options
    episode = read_episode(path, episode_id, images=bool(cameras), sim=False)
    example = episode_example(
        config,
        episode,
        numeric,
        image_size=image_size,
        joint_dim=joint_dim,
        pooled=pooled,
        png=png,
        cameras=cameras,
    )
    return key, example


__all__ = [
    "JOINT_LIMIT_TOLERANCE",
    "MIN_STEPS",
    "PNG_COMPRESSION",
    "ConvertedEpisode",
    "check_episode",
    "check_flags",
    "check_widths",
    "convert_numeric",
    "encode_png",
    "episode_example",
    "make_example",
    "resize_frames",
    "third_person_camera",
    "wrist_camera",
]
