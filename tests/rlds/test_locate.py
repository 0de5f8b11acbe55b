"""One dataset locator: validate, export and diagnose fail alike on the same bad name."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from xembody.errors import DatasetError, DatasetNotFoundError
from xembody.rlds.locate import DatasetLocation, locate, parse_name


def _prepare(root: Path, config: str, version: str, complete: bool = True) -> Path:
    path = root / "xdemo" / config / version
    path.mkdir(parents=True)
    if complete:
        for name in ("dataset_info.json", "features.json"):
            (path / name).write_text("{}")
    return path


def test_parse_name_forms() -> None:
    assert parse_name("xdemo/panda") == ("panda", None)
    assert parse_name("panda:2.0.0") == ("panda", "2.0.0")
    assert parse_name(" xdemo/all:1.0.0 ") == ("all", "1.0.0")
    for bad in ("tfds/xdemo/x", "xdemo", "xdemo/", "", "xdemo/panda:latest"):
        with pytest.raises(DatasetNotFoundError, match="dataset name"):
            parse_name(bad)


def test_locate_picks_the_newest_complete_version(tmp_path: Path) -> None:
    _prepare(tmp_path, "panda", "1.0.0")
    _prepare(tmp_path, "panda", "2.0.0")
    _prepare(tmp_path, "panda", "10.0.0", complete=False)  # an interrupted build
    (tmp_path / "xdemo" / "panda" / ".aside-2.0.0").mkdir()
    loc = locate("xdemo/panda", tmp_path)
    assert loc == DatasetLocation("xdemo", "panda", "2.0.0", tmp_path)
    assert loc.path == tmp_path / "xdemo" / "panda" / "2.0.0"
    assert loc.tfds_name == "xdemo/panda:2.0.0"
    assert locate("panda:1.0.0", tmp_path).version == "1.0.0"
    with pytest.raises(DatasetNotFoundError, match=r"10\.0\.0 has no dataset_info.json"):
        locate("xdemo/panda:10.0.0", tmp_path)
    with pytest.raises(DatasetNotFoundError, match=r"version 3.0.0 not found .*1.0.0, 2.0.0"):
        locate("xdemo/panda:3.0.0", tmp_path)
    with pytest.raises(DatasetNotFoundError, match=r"did you mean 'panda'.*built configs"):
        locate("xdemo/pand", tmp_path)


def test_locate_default_data_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _prepare(tmp_path, "ur5e", "2.0.0")
    monkeypatch.setenv("TFDS_DATA_DIR", str(tmp_path))
    assert locate("xdemo/ur5e").data_dir == tmp_path


def _validate(name: str, data_dir: Path) -> Any:
    from xembody.validate import validate_dataset

    return validate_dataset(name, data_dir)


def _export(name: str, data_dir: Path) -> Any:
    from xembody.interchange.lerobot_export import export_lerobot

    return export_lerobot(name, data_dir / "out", data_dir=data_dir)


def _diagnose(name: str, data_dir: Path) -> Any:
    from xembody.diagnose.data import load_episodes

    return load_episodes(name, "train", data_dir=data_dir)


@pytest.mark.parametrize("consumer", [_validate, _export, _diagnose])
@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("tfds/xdemo/panda", r"dataset name: expected 'xdemo/<config>"),
        ("xdemo/pandaa", r"xdemo/pandaa: no prepared config .*did you mean 'panda'"),
        ("xdemo/panda:9.9.9", r"xdemo/panda: version 9.9.9 not found"),
    ],
)
def test_same_bad_name_same_error_everywhere(
    tmp_path: Path, consumer: Callable[[str, Path], Any], name: str, message: str
) -> None:
    _prepare(tmp_path, "panda", "2.0.0")
    with pytest.raises(DatasetNotFoundError, match=message) as info:
        consumer(name, tmp_path)
    assert isinstance(info.value, DatasetError) and isinstance(info.value, LookupError)


def test_cli_reports_the_locator_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from xembody.cli import main

    _prepare(tmp_path, "panda", "2.0.0")
    for argv in (
        ["validate", "xdemo/pandaa", "--data-dir", str(tmp_path)],
        [
            "export",
            "lerobot",
            "xdemo/pandaa",
            "--out",
            str(tmp_path / "o"),
            "--data-dir",
            str(tmp_path),
        ],
    ):
        assert main(argv) == 2
        assert "error: xdemo/pandaa: no prepared config" in capsys.readouterr().err
