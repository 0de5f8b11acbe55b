"""Shared fixtures of the validation tests: one small raw directory and its ``xdemo/all`` build."""

from __future__ import annotations

from pathlib import Path

import pytest
from validate_recordings import NAME, ROBOTS, build_all, write_task_recordings

from xembody.robots.registry import load_registry
from xembody.validate import ValidationReport, validate_dataset


@pytest.fixture(scope="session")
def raw(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("validate_raw")
    registry = load_registry()
    write_task_recordings(root, [registry[r] for r in ROBOTS], sessions=2, episodes=2, steps=30)
    return root


@pytest.fixture(scope="session")
def clean(raw: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, ValidationReport]:
    data_dir = build_all(raw, tmp_path_factory.mktemp("validate_clean"))
    return data_dir, validate_dataset(NAME, data_dir)
