"""The layers are import-linter contracts (pyproject.toml, ``[tool.importlinter]``): the package
keeps them, and a copy of it with one back-import added breaks them, naming the import."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")


def _lint(package_parent: Path) -> subprocess.CompletedProcess[str]:
    """``lint-imports`` on the ``xembody`` package found in ``package_parent``, with the
    contracts of the repository's pyproject.toml."""
    return subprocess.run(
        [str(LINT_IMPORTS), "--no-cache", "--config", str(ROOT / "pyproject.toml")],
        capture_output=True,
        text=True,
        cwd=package_parent,
        env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(package_parent)},
        timeout=300,
    )


@pytest.fixture(scope="module")
def package_copy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    parent = tmp_path_factory.mktemp("layers")
    shutil.copytree(
        ROOT / "xembody", parent / "xembody", ignore=shutil.ignore_patterns("__pycache__", "urdf")
    )
    return parent


def test_the_package_keeps_its_layers() -> None:
    proc = _lint(ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "2 kept, 0 broken" in proc.stdout


@pytest.mark.parametrize(
    ("module", "line", "broken"),
    [
        # the core reaching up into the simulator layer
        ("robots/kinematics.py", "from xembody.sim.check import check_robot", "xembody.robots is not allowed to import xembody.sim"),
        # the simulator layer reaching up into the environments
        ("sim/urdf_robot.py", "import xembody.envs.env", "xembody.sim is not allowed to import xembody.envs"),
        # validate importing a simulator, even lazily inside a function
        ("validate/report.py", "def _f():\n    import mujoco", "xembody.validate is not allowed to import mujoco"),
    ],
)  # fmt: skip
def test_a_back_import_breaks_a_contract(
    package_copy: Path, module: str, line: str, broken: str
) -> None:
    path = package_copy / "xembody" / module
    original = path.read_text(encoding="utf-8")
    try:
        path.write_text(f"{original}\n\n{line}  # noqa\n", encoding="utf-8")
        proc = _lint(package_copy)
    finally:
        path.write_text(original, encoding="utf-8")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert broken in proc.stdout, proc.stdout
    assert f"xembody.{module[:-3].replace('/', '.')} ->" in proc.stdout, proc.stdout
