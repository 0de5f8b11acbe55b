"""Foundation: light import, CLI basics, one exception hierarchy."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import xembody
from xembody import errors
from xembody.cli import main

HEAVY = ("tensorflow", "robosuite", "mujoco", "torch", "tensorflow_datasets")


def test_import_is_light() -> None:
    code = (
        "import sys, json, xembody, xembody.robots, xembody.cli; "
        f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == []


def test_version_flag(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"xembody {xembody.__version__}"


def test_help_lists_only_working_commands(capsys: pytest.CaptureFixture[str]) -> None:
    from xembody.cli import COMMAND_MODULES

    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    for name in COMMAND_MODULES:
        assert name in text


def test_unknown_command_is_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["no-such-command"])
    assert exc.value.code == 2
    assert "error:" in capsys.readouterr().err


def test_xembody_error_becomes_one_line_and_exit_2() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "xembody", "robots", "show", "pandaa"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: unknown embodiment 'pandaa'")
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    ("cls", "builtin"),
    [
        (errors.UnknownEmbodimentError, LookupError),
        (errors.ConfigError, ValueError),
        (errors.RegistryError, ValueError),
        (errors.URDFError, ValueError),
        (errors.RecordingError, ValueError),
        (errors.DatasetError, ValueError),
        (errors.DatasetNotFoundError, LookupError),
        (errors.DatasetNotFoundError, errors.DatasetError),
    ],
)
def test_errors_inherit_base_and_builtin(cls: type, builtin: type) -> None:
    assert issubclass(cls, errors.XEmbodyError)
    assert issubclass(cls, builtin)


@pytest.mark.parametrize(
    "cls", [errors.ConfigError, errors.URDFError, errors.RecordingError, errors.DatasetError]
)
def test_data_errors_are_not_runtime_errors(cls: type) -> None:
    assert not issubclass(cls, RuntimeError)


def test_closest_suggests() -> None:
    assert errors.closest("pandaa", ["panda", "ur5e"]) == " (did you mean 'panda'?)"
    assert errors.closest("zzz", ["panda"]) == ""


def test_usage_error_is_raised_only_by_the_cli() -> None:
    """Library code raises ``ConfigError`` or a data error; ``UsageError`` is for CLI flags."""
    import ast
    from pathlib import Path

    root = Path(xembody.__file__).parent
    found = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if rel.startswith("cli/") or rel == "errors.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (isinstance(node, ast.Name) and node.id == "UsageError") or (
                isinstance(node, ast.alias) and node.name == "UsageError"
            ):
                found.append(f"{rel}:{getattr(node, 'lineno', '?')}")
    assert not found, f"UsageError outside xembody/cli: {found}"
