"""The one feature spec of ``xdemo``: every builder config derives its features from here.

:func:`feature_spec` returns a plain description (:class:`FeatureLayout`, no TensorFlow) and
:func:`tfds_features` turns it into ``tfds.features``. Per embodiment (``xdemo/<robot>``)
``observation/joint_state`` has exactly the robot's DoF; in the pooled ``xdemo/all`` it is
zero-padded to the largest DoF in the registry, with ``observation/joint_state_mask`` (true for a
real joint) and ``episode_metadata/dof``. ``raw_action`` and ``observation/object_state`` are
variable-length float64 vectors (``Tensor(shape=(None,), encoding='bytes')``): lossless whatever
the native command or task object layout; within one episode their length is constant. Every
float64 feature uses ``encoding='bytes'``: TFDS's default ``float_list`` would round it to float32.
``episode_metadata/action_mask`` (7 bools, every config) is the embodiment's registry
``action_mask``: which action dimensions it commands.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

#: Step features in order: name -> (kind, shape, dtype, doc). kind: tensor, image, text, scalar.
STEP_DOCS: dict[str, str] = {
    "observation/image": "third-person camera, uint8 HxWx3, upright (row 0 = top)",
    "observation/wrist_image": "eye-in-hand camera, uint8 HxWx3 (zeros if the robot has none)",
    "observation/state": "[x, y, z, qx, qy, qz, qw, gripper_width] TCP in canonical base frame",
    "observation/joint_state": "native arm joint positions (rad), registry joint order",
    "observation/joint_state_mask": "xdemo/all only: true for a real joint, false for padding",
    "observation/object_state": "task object state as recorded (variable length)",
    "observation/timestamp": "seconds since episode start",
    "action": "scaled 7-D common action [dx, dy, dz, droll, dpitch, dyaw, gripper]",
    "raw_action": "robot-native command exactly as sent (variable length)",
    "reward": "reward for the action taken at this step",
    "discount": "1.0 everywhere",
    "is_first": "true on the first step only",
    "is_last": "true on the last step only",
    "is_terminal": "true on the last step when the episode ended by success or failure",
    "language_instruction": "one canonical instruction per task",
}


METADATA_DOCS: dict[str, str] = {
    "episode_metadata/action_mask": "registry action_mask: true for an action dimension the "
    "embodiment commands; false dims (e.g. fetch's rotation) carry no command and are left out "
    "of losses, pooled statistics and cross-embodiment checks",
}


@dataclass(frozen=True)
class FeatureLayout:
    """Shapes of one builder config's features.

    ``joint_dim``: length of ``observation/joint_state`` (DoF, or max DoF when ``pooled``);
    ``image_shape``: ``(H, W, 3)`` of both cameras.
    """

    joint_dim: int
    image_shape: tuple[int, int, int]
    pooled: bool

    @property
    def image_size(self) -> tuple[int, int]:
        return self.image_shape[0], self.image_shape[1]


def feature_spec(
    joint_dim: int, image_size: tuple[int, int], *, pooled: bool = False
) -> FeatureLayout:
    """The layout for a config with ``joint_dim`` joint columns and ``(H, W)`` images."""
    height, width = (int(v) for v in image_size)
    if height < 1 or width < 1:
        from xembody.errors import UsageError

        raise UsageError(f"image_size: expected positive (H, W), found {image_size!r}")
    return FeatureLayout(int(joint_dim), (height, width, 3), pooled)


def tfds_features(layout: FeatureLayout) -> Any:
    """``tfds.features.FeaturesDict`` for ``layout`` (imports TensorFlow Datasets)."""
    import numpy as np
    import tensorflow_datasets as tfds

    f = tfds.features
    observation: dict[str, Any] = {
        "image": f.Image(
            shape=layout.image_shape,
            dtype=np.uint8,
            encoding_format="png",  # lossless; the builder writes the PNG bytes itself
            doc=STEP_DOCS["observation/image"],
        ),
        "wrist_image": f.Image(
            shape=layout.image_shape,
            dtype=np.uint8,
            encoding_format="png",  # lossless; the builder writes the PNG bytes itself
            doc=STEP_DOCS["observation/wrist_image"],
        ),
        "state": f.Tensor(shape=(8,), dtype=np.float32, doc=STEP_DOCS["observation/state"]),
        "joint_state": f.Tensor(
            shape=(layout.joint_dim,),
            dtype=np.float64,
            encoding="bytes",  # lossless: the default float_list would round to float32
            doc=STEP_DOCS["observation/joint_state"],
        ),
        "object_state": f.Tensor(
            shape=(None,),
            dtype=np.float64,
            encoding="bytes",
            doc=STEP_DOCS["observation/object_state"],
        ),
        "timestamp": f.Tensor(
            shape=(), dtype=np.float64, encoding="bytes", doc=STEP_DOCS["observation/timestamp"]
        ),
    }
    if layout.pooled:
        observation["joint_state_mask"] = f.Tensor(
            shape=(layout.joint_dim,), dtype=np.bool_, doc=STEP_DOCS["observation/joint_state_mask"]
        )
    steps = {
        "observation": f.FeaturesDict(observation),
        "action": f.Tensor(shape=(7,), dtype=np.float32, doc=STEP_DOCS["action"]),
        "raw_action": f.Tensor(
            shape=(None,), dtype=np.float64, encoding="bytes", doc=STEP_DOCS["raw_action"]
        ),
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
        "dof": f.Scalar(dtype=np.int32, doc="number of arm joints of the embodiment"),
        "action_mask": f.Tensor(
            shape=(7,), dtype=np.bool_, doc=METADATA_DOCS["episode_metadata/action_mask"]
        ),
        "has_image": f.Scalar(dtype=np.bool_, doc="false: observation/image is all zeros"),
        "has_wrist_image": f.Scalar(
            dtype=np.bool_, doc="false: observation/wrist_image is all zeros (no wrist camera)"
        ),
    }
    return f.FeaturesDict({"steps": f.Dataset(steps), "episode_metadata": f.FeaturesDict(metadata)})


__all__ = ["METADATA_DOCS", "STEP_DOCS", "FeatureLayout", "feature_spec", "tfds_features"]
