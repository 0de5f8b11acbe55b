"""The maintainer tools under tools/ load and parse their arguments (ruff and mypy cover them
too: `make lint`, `make typecheck`). What they generate is checked where it is used: the built-in
URDFs and finger pads by tests/sim/test_builtins.py, Fetch's URDF by tests/sim/test_fetch_check.py."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOLS = ROOT / "tools"
#: tools that run inside another project's environment (LeRobot): compiled here, not run
FOREIGN = {"lerobot_dataset_check.py"}


@pytest.mark.parametrize(
    "tool", sorted(p.name for p in TOOLS.glob("*.py") if p.name not in FOREIGN)
)
def test_tool_loads_and_shows_its_help(tool: str) -> None:
    proc = subprocess.run(
        [sys.executable, str(TOOLS / tool), "--help"],
        capture_output=True, text=True, cwd=ROOT, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith("usage:"), proc.stdout[:500]


def test_the_foreign_and_shell_tools_compile() -> None:
    for name in FOREIGN:
        compile((TOOLS / name).read_text(encoding="utf-8"), name, "exec")
    for script in TOOLS.glob("*.sh"):
        proc = subprocess.run(["bash", "-n", str(script)], capture_output=True, text=True)
        assert proc.returncode == 0, f"{script.name}: {proc.stderr}"
