"""Fixtures of the rlds tests: the small synthetic recordings and their plain build."""

from __future__ import annotations

from pathlib import Path

import pytest
from small_build import plain_build, write_raw


@pytest.fixture(scope="module")
def raw_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_raw(tmp_path_factory.mktemp("raw"))


@pytest.fixture(scope="module")
def plain(raw_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return plain_build(raw_dir, tmp_path_factory.mktemp("plain"))
