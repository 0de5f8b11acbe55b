"""One exception hierarchy for xembody.

Every error raised on bad user input is an :class:`XEmbodyError`. Subclasses also inherit the
matching built-in exception, so ``except LookupError`` keeps working for callers who do not know
xembody. The CLI turns any ``XEmbodyError`` into ``error: <message>`` and exit status 2.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class XEmbodyError(Exception):
    """Base class of every error xembody raises on purpose."""


class ConfigError(XEmbodyError, ValueError):
    """A configuration value is invalid (names the field, what was expected and what was found)."""


class RegistryError(ConfigError):
    """The embodiment registry file is unreadable or invalid."""


class UnknownEmbodimentError(XEmbodyError, LookupError):
    """An embodiment name is not in the registry."""


class URDFError(XEmbodyError, ValueError):
    """A URDF file cannot be parsed or does not describe a usable arm."""


class KinematicsError(XEmbodyError, ValueError):
    """Kinematic inputs have the wrong shape, or inverse kinematics did not converge."""


class RecordingError(XEmbodyError, ValueError):
    """A native recording is truncated, malformed, or contains invalid numbers."""


class DatasetError(XEmbodyError, ValueError):
    """A dataset (built, exported or being built) is missing, malformed or fails its checks.

    A data error, not a runtime failure: it subclasses ``ValueError``, never ``RuntimeError``.
    """


class DatasetNotFoundError(DatasetError, LookupError):
    """A dataset name, version or data dir does not resolve to a prepared build.

    The one error of :func:`xembody.rlds.locate.locate`, so validate, export and diagnose fail
    alike for the same bad name.
    """


class EnvError(XEmbodyError, RuntimeError):
    """A simulated environment could not be built or stepped."""


class ResultRecordError(XEmbodyError, ValueError):
    """A results record (``results/<name>.record.json``) is missing, malformed or in the way."""


class UsageError(XEmbodyError, ValueError):
    """A command-line argument is out of range or inconsistent (meant for ``xembody.cli``;
    library functions raise :class:`ConfigError` for a bad argument value)."""


def closest(name: str, valid: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest valid name, or ``""`` if none is close."""
    matches = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.5)
    return f" (did you mean {matches[0]!r}?)" if matches else ""


def check_choice(
    field: str,
    value: str,
    choices: Iterable[str],
    error: type[XEmbodyError] = ConfigError,
) -> str:
    """``value`` if it is one of ``choices``; else ``error`` naming ``field``, the choices and the
    closest one (``field: expected one of [...], found 'x' (did you mean 'y'?)``)."""
    valid = list(choices)
    if value not in valid:
        raise error(
            f"{field}: expected one of {valid}, found {value!r}{closest(str(value), valid)}"
        )
    return value


__all__ = [
    "ConfigError",
    "DatasetError",
    "DatasetNotFoundError",
    "EnvError",
    "KinematicsError",
    "RecordingError",
    "RegistryError",
    "ResultRecordError",
    "URDFError",
    "UnknownEmbodimentError",
    "UsageError",
    "XEmbodyError",
    "check_choice",
    "closest",
]
