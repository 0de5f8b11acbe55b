"""The embodiment card (``embodiment.json``): what a dataset's numbers mean, as plain JSON.

One format for three uses (docs/conventions.md, "The embodiment card"):

- xembody's own per-config card, written into every build's ``<data_dir>/xdemo/<config>/<version>/``
  and carried by the LeRobot and Minari exports (:func:`xdemo_card`);
- the output of ``xembody audit --card``: the conventions inferred for a dataset xembody did not
  write, ``"undetermined"`` where the data cannot tell;
- the input of ``xembody ingest --card``, which converts such a dataset into the common convention
  and refuses any field it needs that the card leaves undetermined.

A card names OXE's ``action_encoding`` and ``state_encoding``, the robot(s) (URDF identity and
SHA-256), the control rate, the frames, and describes every field of the state, the action and the
joints: where it is (``key`` and ``index`` ``[start, stop)``), absolute or delta, the rotation
representation and Euler order, units, scale or normalization, the delta frame, the gripper's
quantity, polarity and range. :func:`load_card` validates every field and raises
:class:`CardError` naming the file and the field (``action.rotation.order``); unknown keys are
refused with the closest valid name, so a typo in a hand edit is not silently ignored.

This package is simulator-free and imports neither TensorFlow nor h5py.
"""

from xembody.normalize.card.model import (
    ACTION_KINDS,
    ANGLE_UNITS,
    CARD_FILE,
    EULER_AXES,
    EULER_ORDERS,
    FRAMES,
    GRIPPER_MODES,
    GRIPPER_QUANTITIES,
    LENGTH_UNITS,
    NORMALIZATIONS,
    OXE_ACTION_ENCODINGS,
    OXE_STATE_ENCODINGS,
    POLARITIES,
    ROTATION_SIZES,
    SCHEMA,
    SCHEMA_VERSION,
    UNDETERMINED,
    ActionSpec,
    CardError,
    EmbodimentCard,
    Frames,
    GripperField,
    JointsField,
    Normalization,
    PositionField,
    RobotIdentity,
    RotationField,
    Slot,
    StateSpec,
)
from xembody.normalize.card.parse import card_from_dict, load_card, read_card, write_card
from xembody.normalize.card.xdemo import (
    XDEMO_FRAMES_BASE,
    XDEMO_FRAMES_TCP,
    XDEMO_ROTATION_SCALE,
    XDEMO_TRANSLATION_SCALE,
    robot_identity,
    urdf_sha256,
    with_robot,
    xdemo_card,
)

__all__ = [
    "ACTION_KINDS",
    "ANGLE_UNITS",
    "CARD_FILE",
    "EULER_AXES",
    "EULER_ORDERS",
    "FRAMES",
    "GRIPPER_MODES",
    "GRIPPER_QUANTITIES",
    "LENGTH_UNITS",
    "NORMALIZATIONS",
    "OXE_ACTION_ENCODINGS",
    "OXE_STATE_ENCODINGS",
    "POLARITIES",
    "ROTATION_SIZES",
    "SCHEMA",
    "SCHEMA_VERSION",
    "UNDETERMINED",
    "XDEMO_FRAMES_BASE",
    "XDEMO_FRAMES_TCP",
    "XDEMO_ROTATION_SCALE",
    "XDEMO_TRANSLATION_SCALE",
    "ActionSpec",
    "CardError",
    "EmbodimentCard",
    "Frames",
    "GripperField",
    "JointsField",
    "Normalization",
    "PositionField",
    "RobotIdentity",
    "RotationField",
    "Slot",
    "StateSpec",
    "card_from_dict",
    "load_card",
    "read_card",
    "robot_identity",
    "urdf_sha256",
    "with_robot",
    "write_card",
    "xdemo_card",
]
