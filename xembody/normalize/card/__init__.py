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

from xembody.normalize.card import edit, model, parse, xdemo
from xembody.normalize.card.edit import *  # noqa: F403
from xembody.normalize.card.model import *  # noqa: F403
from xembody.normalize.card.parse import *  # noqa: F403
from xembody.normalize.card.xdemo import *  # noqa: F403

__all__ = [*edit.__all__, *model.__all__, *parse.__all__, *xdemo.__all__]
