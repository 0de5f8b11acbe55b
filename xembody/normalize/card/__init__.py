"""The embodiment card (``embodiment.json``): what a dataset's numbers mean, as plain JSON.

One format for three uses (docs/conventions.md, "The embodiment card"):

- xembody's own per-config card, written into every build's ``<data_dir>/xdemo/<config>/<version>/``
  and carried by the LeRobot and Minari exports (:func:`xdemo_card`);
- the output of ``xembody audit --card``: the conventions inferred for a dataset xembody did not
  write, undetermined where the data cannot tell;
- the input of ``xembody ingest --card``, which converts such a dataset into the common convention
  and refuses any field it needs that the card leaves undetermined.

A card holds the :class:`~xembody.normalize.conventions.Conventions` (the one convention
vocabulary), the feature keys they apply to, the robots (URDF identity and SHA-256), the cameras,
and two blocks derived from the conventions for readers: OXE's ``action_encoding`` /
``state_encoding`` and a field-by-field ``layout`` (index ranges, absolute or delta, rotation
representation and order, units, scale, frame, gripper range and polarity, lag). :func:`load_card`
validates every field and raises :class:`CardError` naming the file and the field.

This package is simulator-free and imports neither TensorFlow nor h5py.
"""

from xembody.normalize.card.model import (
    CARD_FILE,
    NO_OXE_ENCODING,
    OXE_ACTION_ENCODINGS,
    OXE_STATE_ENCODINGS,
    SCHEMA,
    SCHEMA_VERSION,
    CardError,
    CardKeys,
    EmbodimentCard,
    RobotIdentity,
    layout,
    oxe_action_encoding,
    oxe_state_encoding,
)
from xembody.normalize.card.parse import card_from_dict, load_card, read_card, write_card
from xembody.normalize.card.xdemo import (
    XDEMO_CAMERAS,
    XDEMO_KEYS,
    robot_identity,
    urdf_sha256,
    with_robot,
    xdemo_card,
)

__all__ = [
    "CARD_FILE",
    "NO_OXE_ENCODING",
    "OXE_ACTION_ENCODINGS",
    "OXE_STATE_ENCODINGS",
    "SCHEMA",
    "SCHEMA_VERSION",
    "XDEMO_CAMERAS",
    "XDEMO_KEYS",
    "CardError",
    "CardKeys",
    "EmbodimentCard",
    "RobotIdentity",
    "card_from_dict",
    "layout",
    "load_card",
    "oxe_action_encoding",
    "oxe_state_encoding",
    "read_card",
    "robot_identity",
    "urdf_sha256",
    "with_robot",
    "write_card",
    "xdemo_card",
]
