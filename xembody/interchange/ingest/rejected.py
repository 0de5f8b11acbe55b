"""What a reader yields in place of an episode it cannot read: the file, the episode, the error.

Readers of :mod:`xembody.interchange.ingest` yield a :class:`Rejected` for an episode (or a whole
input file) that fails while it is read, and go on with the next one, so that
``xembody ingest --on-bad-recording quarantine`` can still write the good episodes of a file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from xembody.errors import DatasetError, RecordingError, XEmbodyError

#: The errors that reject one episode or file (anything else, e.g. a usage error, stops ingest).
REJECTING_ERRORS: tuple[type[XEmbodyError], ...] = (RecordingError, DatasetError)


@dataclass(frozen=True, eq=False)
class Rejected:
    """An episode of ``file`` that could not be read (``episode`` None: the whole file).

    ``episode``: its name in the file (``data/demo_3``, ``episode_2``, ``episode 4``);
    ``error``: the error, whose message names the file, the episode and the field.
    """

    file: Path
    episode: str | None
    error: XEmbodyError


__all__ = ["REJECTING_ERRORS", "Rejected"]
