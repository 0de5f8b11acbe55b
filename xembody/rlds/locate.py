"""Where a built ``xdemo`` config lives: one locator for validate, export and diagnose.

``locate("xdemo/panda")`` (or ``"xdemo/panda:2.0.0"``, or a bare ``"panda"``) resolves the TFDS
data dir (``$TFDS_DATA_DIR`` or ``~/tensorflow_datasets`` unless given), the config directory and
the version (the newest complete one unless the name pins it) and returns a
:class:`DatasetLocation`. Anything wrong with the name, the data dir, the config or the version is
one :class:`~xembody.errors.DatasetNotFoundError` that names what was looked for and what exists.
Pure path work: no TensorFlow.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from xembody.errors import DatasetNotFoundError, closest

DATASET = "xdemo"
#: A prepared version directory holds both (TFDS writes them last).
_COMPLETE = ("dataset_info.json", "features.json")
_VERSION = re.compile(r"^\d+\.\d+\.\d+$")


def default_data_dir() -> Path:
    """``$TFDS_DATA_DIR`` or ``~/tensorflow_datasets`` (TFDS's own default)."""
    env = os.environ.get("TFDS_DATA_DIR")
    return Path(env).expanduser() if env else Path("~/tensorflow_datasets").expanduser()


@dataclass(frozen=True)
class DatasetLocation:
    """A prepared ``xdemo`` config: ``data_dir / dataset / config / version``."""

    dataset: str
    config: str
    version: str
    data_dir: Path

    @property
    def path(self) -> Path:
        """The version directory (what ``tfds.builder_from_directory`` opens)."""
        return self.data_dir / self.dataset / self.config / self.version

    @property
    def name(self) -> str:
        """``xdemo/<config>`` (what messages and ``tfds.load`` use)."""
        return f"{self.dataset}/{self.config}"

    @property
    def tfds_name(self) -> str:
        """``xdemo/<config>:<version>``: the exact build, for ``tfds.load``."""
        return f"{self.name}:{self.version}"


def parse_name(name: str) -> tuple[str, str | None]:
    """``xdemo/<config>[:<version>]`` or ``<config>[:<version>]`` -> (config, version or None)."""
    text = name.strip().strip("/")
    version = None
    if ":" in text:
        text, version = text.split(":", 1)
        if not _VERSION.match(version):
            raise DatasetNotFoundError(
                f"dataset name {name!r}: expected a version like 2.0.0 after ':', found {version!r}"
            )
    parts = text.split("/")
    if len(parts) == 1 and parts[0] and parts[0] != DATASET:
        return parts[0], version
    if len(parts) == 2 and parts[0] == DATASET and parts[1]:
        return parts[1], version
    raise DatasetNotFoundError(
        f"dataset name: expected '{DATASET}/<config>[:<version>]' (e.g. xdemo/all), found {name!r}"
    )


def _version_key(text: str) -> tuple[int, ...]:
    return tuple(int(v) for v in text.split("."))


def locate(name: str, data_dir: str | os.PathLike[str] | None = None) -> DatasetLocation:
    """The prepared build of ``name`` under ``data_dir`` (see the module docstring)."""
    config, version = parse_name(name)
    root = Path(data_dir).expanduser() if data_dir is not None else default_data_dir()
    label = f"{DATASET}/{config}"
    if not root.is_dir():
        raise DatasetNotFoundError(
            f"{label}: data dir {root} does not exist (build it first with 'xembody build')"
        )
    config_dir = root / DATASET / config
    if not config_dir.is_dir():
        built = sorted(
            p.name for p in (root / DATASET).glob("*") if p.is_dir() and not p.name.startswith(".")
        )
        raise DatasetNotFoundError(
            f"{label}: no prepared config at {config_dir}{closest(config, built)}; built configs "
            f"in {root / DATASET}: {', '.join(built) or 'none'} (build it first with "
            "'xembody build')"
        )
    versions = sorted(
        (p.name for p in config_dir.iterdir() if p.is_dir() and _VERSION.match(p.name)),
        key=_version_key,
    )
    complete = [v for v in versions if all((config_dir / v / f).is_file() for f in _COMPLETE)]
    if version is not None:
        if version not in versions:
            raise DatasetNotFoundError(
                f"{label}: version {version} not found in {config_dir} "
                f"(found: {', '.join(versions) or 'none'})"
            )
        if version not in complete:
            raise DatasetNotFoundError(
                f"{label}: {config_dir / version} has no {' / '.join(_COMPLETE)} (incomplete build?)"
            )
        chosen = version
    elif complete:
        chosen = complete[-1]
    else:
        raise DatasetNotFoundError(
            f"{label}: {config_dir} holds no complete version directory "
            f"(found: {', '.join(versions) or 'none'}; an interrupted build?)"
        )
    return DatasetLocation(dataset=DATASET, config=config, version=chosen, data_dir=root)


__all__ = ["DATASET", "DatasetLocation", "default_data_dir", "locate", "parse_name"]
