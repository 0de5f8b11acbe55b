"""One native episode -> one ``xdemo`` example, and the checks that quarantine an episode.

Formulas (also in the dataset card), for an episode of ``T`` steps:

- ``state[t] = [p_t, quat_xyzw(R_t), width_t]`` with ``T_t = [R_t, p_t]`` the TCP pose from URDF
  forward kinematics of ``joint_positions[t]`` (``xembody.normalize.state_from_joints``) and
  ``width_t`` the finger gap from ``gripper_qpos[t]``.
- for ``t < T - 1``: ``raw[t] = [p_{t+1} - p_t, rpy(R_{t+1} R_t^T), g_t]`` where ``g_t`` is the
  *commanded* gripper opening ``common_action[t, 6]`` (1 = open) of the recording (the reached
  opening under-states a close command on a grasped object); motion is recomputed from the
  joints, never copied from the recorded ``common_action``.
- the last step (``t = T - 1``) has no next pose: ``raw[T-1] = [0, 0, 0, 0, 0, 0, g_{T-1}]``
  (zero motion, the last gripper target).
- ``action[t] = clip(raw[t] / [0.05, 0.05, 0.05, 0.5, 0.5, 0.5, 1], -1, 1)`` (gripper in [0, 1]).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from xembody.collect.checks import JOINT_LIMIT_TOLERANCE, MIN_STEPS, check_episode
from xembody.collect.recording import Episode, read_episode
from xembody.errors import XEmbodyError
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


@dataclass(frozen=True, eq=False)
class ConvertedEpisode:
    """The numeric part of one example (no images).

    ``state  # (T, 8) f32``, ``action  # (T, 7) f32`` scaled, ``clipped_count``/``outlier_count
    # (7,)`` from the scaler.
    """

    state: np.ndarray
    action: np.ndarray
    clipped_count: np.ndarray
    outlier_count: np.ndarray


def convert_numeric(
    config: RobotConfig, episode: Episode, rotation: str = "rpy"
) -> ConvertedEpisode:
    """State and scaled action of ``episode`` by the module's formulas."""
    from xembody.normalize.actions import actions_from_poses
    from xembody.normalize.scaling import ActionScaler
    from xembody.normalize.state import gripper_widths, state_from_poses, tcp_poses

    q, gq = episode.joint_positions, episode.gripper_qpos
    if gq.shape[1] == 0:
        gq = np.zeros((episode.num_steps,))
    # == state_from_joints / actions_from_joints, sharing one forward-kinematics pass
    T_base_tcp = tcp_poses(config, q)  # (T, 4, 4)
    state = state_from_poses(T_base_tcp, gripper_widths(config, gq, (episode.num_steps,)))
    g_cmd = episode.common_action[:, 6]  # (T,) commanded opening
    raw = np.zeros((episode.num_steps, 7), dtype=np.float64)
    raw[:-1] = actions_from_poses(T_base_tcp, g_cmd, rotation)
    raw[-1, 6] = g_cmd[-1]
    scaled = ActionScaler(rotation=rotation).scale(raw)
    return ConvertedEpisode(
        state=np.asarray(state, dtype=np.float32),
        action=np.asarray(scaled.scaled, dtype=np.float32),
        clipped_count=scaled.clipped_count,
        outlier_count=scaled.outlier_count,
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


#: zlib level of the stored PNGs: 1 is ~3-5x faster to write than PIL's default 6 and ~15 %
#: larger; PNG is lossless at every level, so the decoded images are the same.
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
    """Problems with the step flags of one episode (``DESIGN.md``: first/last/terminal rules)."""
    problems = []
    steps = len(is_first)
    if steps == 0 or not is_first[0] or is_first[1:].any():
        problems.append("is_first: must be true on the first step only")
    if steps == 0 or not is_last[-1] or is_last[:-1].any():
        problems.append("is_last: must be true on the last step only")
    if is_terminal[:-1].any():
        problems.append("is_terminal: may only be true on the last step")
    return problems


def episode_example(
    config: RobotConfig,
    episode: Episode,
    numeric: ConvertedEpisode,
    *,
    image_size: tuple[int, int],
    joint_dim: int,
    pooled: bool,
    png: bool = False,
) -> dict[str, Any]:
    """The TFDS example dict of one episode (images resized to ``image_size``).

    ``png=True`` encodes the images here (:func:`encode_png`, zlib level
    :data:`PNG_COMPRESSION`), also in worker processes, instead of leaving arrays for TFDS to
    encode (TensorFlow's ``encode_png``, level 6, about 3x slower); the decoded pixels are the same.
    A missing camera's zero frames are encoded once.
    """
    T = episode.num_steps
    meta = episode.meta
    blank = np.zeros((T, *image_size, 3), dtype=np.uint8)
    main_cam, wrist_cam = third_person_camera(episode.images), wrist_camera(episode.images)
    image = resize_frames(episode.images[main_cam], image_size) if main_cam else blank
    wrist = resize_frames(episode.images[wrist_cam], image_size) if wrist_cam else blank
    frames: tuple[Any, Any] = (image, wrist)
    if png:
        blank_png = encode_png(blank[:1])[0]
        frames = (
            encode_png(image) if main_cam else [blank_png] * T,
            encode_png(wrist) if wrist_cam else [blank_png] * T,
        )
    joint_state = np.zeros((T, joint_dim), dtype=np.float64)
    joint_state[:, : config.dof] = episode.joint_positions
    is_first = np.arange(T) == 0
    is_last = np.arange(T) == T - 1
    is_terminal = is_last & bool(meta.terminated)
    problems = check_flags(is_first, is_last, is_terminal)
    if problems:  # pragma: no cover - constructed above; kept as the documented invariant
        raise XEmbodyError(f"{meta.key}: {'; '.join(problems)}")
    mask = np.arange(joint_dim) < config.dof
    steps = []
    for t in range(T):
        observation: dict[str, Any] = {
            "image": frames[0][t],
            "wrist_image": frames[1][t],
            "state": numeric.state[t],
            "joint_state": joint_state[t],
            "object_state": episode.object_state[t],
            "timestamp": episode.timestamps[t],
        }
        if pooled:
            observation["joint_state_mask"] = mask
        steps.append(
            {
                "observation": observation,
                "action": numeric.action[t],
                "raw_action": episode.raw_action[t],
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
            "dof": np.int32(config.dof),
            "action_mask": np.asarray(config.action_mask, dtype=np.bool_),
            "has_image": main_cam is not None,
            "has_wrist_image": wrist_cam is not None,
        },
    }


def make_example(job: tuple[Any, ...], options: tuple[Any, ...]) -> tuple[str, dict[str, Any]]:
    """Second pass for one episode: read pixels, assemble ``(key, example)``.

    ``job = (key, file, episode_id, config, numeric)``, ``options = (image_size, joint_dim,
    pooled, png)``. Runs in worker processes and Beam workers too (no TensorFlow import here).
    """
    key, path, episode_id, config, numeric = job
    image_size, joint_dim, pooled, png = options
    episode = read_episode(path, episode_id, images=True, sim=False)
    example = episode_example(
        config, episode, numeric, image_size=image_size, joint_dim=joint_dim, pooled=pooled, png=png
    )
    return key, example


__all__ = [
    "JOINT_LIMIT_TOLERANCE",
    "MIN_STEPS",
    "PNG_COMPRESSION",
    "ConvertedEpisode",
    "check_episode",
    "check_flags",
    "convert_numeric",
    "encode_png",
    "episode_example",
    "make_example",
    "resize_frames",
    "third_person_camera",
    "wrist_camera",
]
