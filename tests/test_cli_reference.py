"""docs/cli.md is the parsers' own help: regenerating it changes nothing."""

from __future__ import annotations

from pathlib import Path

from xembody.cli.reference import PAGE, cli_reference, main

ROOT = Path(__file__).resolve().parents[1]


def test_docs_cli_md_is_current() -> None:
    committed = (ROOT / PAGE).read_text(encoding="utf-8")
    assert committed == cli_reference(), "docs/cli.md is stale: python -m xembody.cli.reference"


def test_every_command_has_a_section_and_the_check_fails_when_stale(tmp_path: Path) -> None:
    text = cli_reference()
    for command in (
        "collect",
        "build",
        "validate",
        "diagnose",
        "ingest",
        "demo",
        "robots register",
    ):
        assert f"\n## xembody {command}\n" in text, command
    (tmp_path / "docs").mkdir()
    (tmp_path / PAGE).write_text(text.replace("--raw DIR", "--out DIR"), encoding="utf-8")
    assert main(["--root", str(tmp_path), "--check"]) == 1
    assert main(["--root", str(tmp_path)]) == 0
    assert main(["--root", str(tmp_path), "--check"]) == 0
