"""The one feature spec of ``xdemo``: every builder config derives its features from here.

:func:`feature_spec` returns a plain description (:class:`FeatureLayout`, no TensorFlow) and
:func:`tfds_features` turns it into ``tfds.features``. Per embodiment (``xdemo/<robot>``)
``observation/joint_state`` has exactly the robot's DoF; in the pooled ``xdemo/all`` it is
zero-padded to the largest DoF in the registry, with ``observation/joint_state_mask`` (true for a
real joint) and ``episode_metadata/dof``.

Every step feature is a fixed-shape number tensor (or a PNG image, or text), so that a reader that
skips TFDS decoding (dlimp / Octo / OpenVLA: ``builder.as_dataset(decoders={"steps":
SkipDecoding()})``) gets numbers: float features are float32 (``float_list``; a float64 ``Tensor``
would need ``encoding='bytes'`` and reach such readers as raw bytes). ``raw_action`` and
``observation/object_state`` are zero-padded to :data:`RAW_ACTION_DIM` and
:data:`OBJECT_STATE_DIM` columns; ``episode_metadata/raw_action_dim`` and
``episode_metadata/object_state_dim`` give each episode's real width. The native float64 values
stay in the recordings (``episode_metadata/file_path``); precision kept: docs/consumers.md.

Cameras: ``observation/image`` and ``observation/wrist_image`` exist only when the build has
camera frames (:attr:`FeatureLayout.cameras`); a dataset recorded without cameras has no image
feature at all (docs/consumers.md, "Missing cameras"). ``episode_metadata/action_mask`` (7 bools,
every config) is the embodiment's registry ``action_mask``: which action dimensions it commands.
``episode_metadata/final_state`` / ``final_joint_state``: the pose the last step's action reached,
so that every step's action is an executed motion (no step is a placeholder).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

#: Columns of the stored ``raw_action`` (native commands are zero-padded to this width).
RAW_ACTION_DIM = 16
#: Columns of the stored ``observation/object_state``: 7 per tracked object, 4 objects at most.
OBJECT_STATE_DIM = 28
#: The camera features, in order, when a build has cameras.
CAMERAS: tuple[str, ...] = ("image", "wrist_image")

#: Step features in order: name -> doc.
STEP_DOCS: dict[str, str] = {
    "observation/image": "third-person camera, uint8 HxWx3, upright (row 0 = top); only in "
    "builds with cameras",
    "observation/wrist_image": "eye-in-hand camera, uint8 HxWx3 (zeros if the robot has none, "
    "see episode_metadata/has_wrist_image); only in builds with cameras",
    "observation/state": "[x, y, z, qx, qy, qz, qw, gripper_width] TCP in canonical base frame; "
    "quaternion sign: q . q_ref >= 0, q_ref = [1, 0, 0, 0] (gripper down)",
    "observation/joint_state": "native arm joint positions (rad, float32), registry joint order",
    "observation/joint_state_mask": "xdemo/all only: true for a real joint, false for padding",
    "observation/object_state": "task objects, 7 per object [x, y, z, qx, qy, qz, qw] in the "
    "canonical base frame, zero-padded to OBJECT_STATE_DIM (episode_metadata/object_state_dim)",
    "observation/timestamp": "seconds since episode start (float32)",
    "action": "scaled 7-D common action [dx, dy, dz, droll, dpitch, dyaw, gripper]",
    "raw_action": "robot-native command as sent (float32), zero-padded to RAW_ACTION_DIM "
    "(episode_metadata/raw_action_dim)",
    "reward": "reward for the action taken at this step",
    "discount": "1.0 everywhere",
    "is_first": "true on the first step only",
    "is_last": "true on the last step only; its action is the executed motion to "
    "episode_metadata/final_state",
    "is_terminal": "true on the last step when the episode ended by success or failure",
    "language_instruction": "one canonical instruction per task",
}


METADATA_DOCS: dict[str, str] = {
    "episode_metadata/action_mask": "registry action_mask: true for an action dimension the "
    "embodiment commands; false dims (e.g. fetch's rotation) carry no command and are left out "
    "of losses, pooled statistics and cross-embodiment checks",
    "episode_metadata/has_joint_state": "false: an end-effector-only episode (ingested through "
    "an embodiment card from data without joints); observation/joint_state is zeros, not a "
    "measurement",
    "episode_metadata/final_state": "the 8-D state the last step's action reached (no step: "
    "no camera frame was taken there); the last action is the motion to it",
    "episode_metadata/final_joint_state": "the joints the last step's action reached (float32, "
    "padded like observation/joint_state)",
    "episode_metadata/final_object_state": "the task objects after the last step's action "
    "(float32, padded like observation/object_state; the last recorded ones where the source "
    "has none after it)",
    "episode_metadata/start": "how the robot was placed at reset: 'canonical' (IK to the task's "
    "start TCP pose) or 'native' (robosuite's initial joints)",
}


@dataclass(frozen=True)
class FeatureLayout:
    """Shapes of one builder config's features.

    ``joint_dim``: length of ``observation/joint_state`` (DoF, or max DoF when ``pooled``);
    ``image_shape``: ``(H, W, 3)`` of the cameras; ``cameras``: the camera features present
    (empty: a build without cameras has no image feature).
    """

    joint_dim: int
    image_shape: tuple[int, int, int]
    pooled: bool
    cameras: tuple[str, ...] = CAMERAS

    @property
    def image_size(self) -> tuple[int, int]:
        return self.image_shape[0], self.image_shape[1]


def feature_spec(
    joint_dim: int,
    image_size: tuple[int, int] | None,
    *,
    pooled: bool = False,
    cameras: tuple[str, ...] = CAMERAS,
) -> FeatureLayout:
    """The layout for a config with ``joint_dim`` joint columns and ``(H, W)`` images.

    ``image_size=None`` (or ``cameras=()``): no camera features.
    """
    from xembody.errors import ConfigError

    unknown = [c for c in cameras if c not in CAMERAS]
    if unknown:
        raise ConfigError(f"cameras: expected names from {list(CAMERAS)}, found {unknown}")
    if image_size is None or not cameras:
        return FeatureLayout(int(joint_dim), (0, 0, 3), pooled, ())
    height, width = (int(v) for v in image_size)
    if height < 1 or width < 1:
        raise ConfigError(f"image_size: expected positive (H, W), found {image_size!r}")
    ordered = tuple(c for c in CAMERAS if c in cameras)
    return FeatureLayout(int(joint_dim), (height, width, 3), pooled, ordered)


def tfds_features(layout: FeatureLayout) -> Any:
    """``tfds.features.FeaturesDict`` for ``layout`` (imports TensorFlow Datasets)."""
    import numpy as np
    import tensorflow_datasets as tfds

    f = tfds.features

    def vector(size: int, doc: str, dtype: Any = np.float32) -> Any:
        return f.Tensor(shape=(size,), dtype=dtype, doc=doc)

    observation: dict[str, Any] = {
        camera: f.Image(
            shape=layout.image_shape,
            dtype=np.uint8,
            encoding_format="png",  # lossless; the builder writes the PNG bytes itself
            doc=STEP_DOCS[f"observation/{camera}"],
        )
        for camera in layout.cameras
    }
    observation.update(
        {
            "state": vector(8, STEP_DOCS["observation/state"]),
            "joint_state": vector(layout.joint_dim, STEP_DOCS["observation/joint_state"]),
            "object_state": vector(OBJECT_STATE_DIM, STEP_DOCS["observation/object_state"]),
            "timestamp": f.Scalar(dtype=np.float32, doc=STEP_DOCS["observation/timestamp"]),
        }
    )
    if layout.pooled:
        observation["joint_state_mask"] = vector(
            layout.joint_dim, STEP_DOCS["observation/joint_state_mask"], np.bool_
        )
    steps = {
        "observation": f.FeaturesDict(observation),
        "action": vector(7, STEP_DOCS["action"]),
        "raw_action": vector(RAW_ACTION_DIM, STEP_DOCS["raw_action"]),
        "reward": f.Scalar(dtype=np.float32, doc=STEP_DOCS["reward"]),
        "discount": f.Scalar(dtype=np.float32, doc=STEP_DOCS["discount"]),
        "is_first": f.Scalar(dtype=np.bool_, doc=STEP_DOCS["is_first"]),
        "is_last": f.Scalar(dtype=np.bool_, doc=STEP_DOCS["is_last"]),
        "is_terminal": f.Scalar(dtype=np.bool_, doc=STEP_DOCS["is_terminal"]),
        "language_instruction": f.Text(doc=STEP_DOCS["language_instruction"]),
    }
    metadata = {
        "embodiment": f.Text(doc="registry name of the robot"),
        "task": f.Text(doc="task name"),
        "success": f.Scalar(dtype=np.bool_, doc="the task was completed"),
        "terminated": f.Scalar(dtype=np.bool_, doc="ended by success/failure, not time limit"),
        "episode_id": f.Text(doc="<robot>/<task>/session_<k>/episode_<id>, unique"),
        "session_id": f.Text(doc="<robot>/<task>/session_<k>: the unit of splitting"),
        "file_path": f.Text(doc="native recording the episode was built from"),
        "start": f.Text(doc=METADATA_DOCS["episode_metadata/start"]),
        "dof": f.Scalar(dtype=np.int32, doc="number of arm joints of the embodiment"),
        "raw_action_dim": f.Scalar(dtype=np.int32, doc="real columns of raw_action"),
        "object_state_dim": f.Scalar(dtype=np.int32, doc="real columns of object_state"),
        "action_mask": vector(7, METADATA_DOCS["episode_metadata/action_mask"], np.bool_),
        "has_image": f.Scalar(dtype=np.bool_, doc="false: observation/image is all zeros"),
        "has_wrist_image": f.Scalar(
            dtype=np.bool_, doc="false: observation/wrist_image is all zeros (no wrist camera)"
        ),
        "has_joint_state": f.Scalar(
            dtype=np.bool_, doc=METADATA_DOCS["episode_metadata/has_joint_state"]
        ),
        "final_state": vector(8, METADATA_DOCS["episode_metadata/final_state"]),
        "final_joint_state": vector(
            layout.joint_dim, METADATA_DOCS["episode_metadata/final_joint_state"]
        ),
        "final_object_state": vector(
            OBJECT_STATE_DIM, METADATA_DOCS["episode_metadata/final_object_state"]
        ),
    }
    return f.FeaturesDict({"steps": f.Dataset(steps), "episode_metadata": f.FeaturesDict(metadata)})


__all__ = [
    "CAMERAS",
    "METADATA_DOCS",
    "OBJECT_STATE_DIM",
    "RAW_ACTION_DIM",
    "STEP_DOCS",
    "FeatureLayout",
    "feature_spec",
    "tfds_features",
]
