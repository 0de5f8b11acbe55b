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


def test_one_vocabulary_and_the_old_spellings(capsys) -> None:  # type: ignore[no-untyped-def]
    from xembody.cli import build_parser

    parser = build_parser()
    for command in (["collect"], ["ingest", "--robot", "r", "--format", "npz", "--input", "i"]):
        args = parser.parse_args([*command, "--raw", "R", "--registry", "reg.json"])
        assert (args.raw, args.registry) == ("R", "reg.json")
    for command in ("collect", "build --raw R", "diagnose", "demo"):
        assert parser.parse_args([*command.split(), "--no-progress"]).no_progress is True
    for command in ("collect", "diagnose", "export lerobot xdemo/panda --out o", "demo"):
        assert parser.parse_args([*command.split(), "--registry", "f"]).registry == "f"
    assert parser.parse_args(["demo"]).image_size == 0  # no cameras
    assert parser.parse_args(["collect", "--image-size", "0"]).image_size == 0
    capsys.readouterr()
    old = parser.parse_args(["collect", "--out", "R", "--no-images"])
    assert (old.raw, old.image_size) == ("R", 0)
    err = capsys.readouterr().err
    assert "--out is deprecated; use --raw" in err
    assert "--no-images is deprecated; use --image-size 0" in err
