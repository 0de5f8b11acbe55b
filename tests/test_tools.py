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


#: Registry numbers are written rounded (gripper values to 6 decimals): one unit in the last
#: place of a recomputed value may land on the other side of a rounding edge.
REGEN_TOL = 2e-6


def _assert_same_entry(made: object, committed: object, where: str) -> None:
    if isinstance(committed, dict):
        assert isinstance(made, dict) and made.keys() == committed.keys(), where
        for key in committed:
            _assert_same_entry(made[key], committed[key], f"{where}.{key}")
    elif isinstance(committed, list):
        assert isinstance(made, list) and len(made) == len(committed), where
        for i, (a, b) in enumerate(zip(made, committed, strict=True)):
            _assert_same_entry(a, b, f"{where}[{i}]")
    elif isinstance(committed, float) and not isinstance(committed, bool):
        assert made == pytest.approx(committed, abs=REGEN_TOL), where
    else:
        assert made == committed, where


def test_export_builtin_urdfs_regenerates_the_committed_entries() -> None:
    """The built-in regeneration reproduces the committed registry entries of panda (public URDF,
    prismatic fingers) and sawyer (exported URDF, finger-pad chains and their gap range)."""
    import json

    proc = subprocess.run(
        [sys.executable, str(TOOLS / "export_builtin_urdfs.py"), "--only", "panda", "sawyer",
         "--dry-run"],
        capture_output=True, text=True, cwd=ROOT, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    made = json.loads(proc.stdout[proc.stdout.index("\n{") :])["embodiments"]
    committed = json.loads((ROOT / "xembody" / "embodiment_registry.json").read_text())
    for name in ("panda", "sawyer"):
        _assert_same_entry(made[name], committed["embodiments"][name], name)
    assert made["sawyer"]["gripper"]["pads"], "sawyer's entry lost its finger pads"
