"""The light core works without the heavy extras, and pyproject declares what the code imports.

The core test runs in a subprocess whose import system refuses every module of the ``[sim]``,
``[rlds]`` and ``[torch]`` extras (a meta-path finder raising ImportError), so no second venv is
needed: if any core path imported one of them, even lazily on the way, it fails here.
"""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: top-level modules of the heavy extras (what the core must never import)
HEAVY = (
    "tensorflow", "tensorflow_datasets", "tensorflow_metadata", "robosuite", "mujoco", "torch",
    "gymnasium", "gymnasium_robotics", "pyarrow", "PIL", "cv2", "matplotlib",
    "apache_beam", "absl", "etils", "pytorch_kinematics",
)  # fmt: skip

_BLOCKER = """
import sys
from importlib.abc import MetaPathFinder

BLOCKED = set(sys.argv[1].split(","))


class Blocker(MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"blocked heavy module {name!r}")
        return None


sys.meta_path.insert(0, Blocker())
"""


def _run_without_heavy(code: str) -> subprocess.CompletedProcess[str]:
    script = _BLOCKER + textwrap.dedent(code)
    return subprocess.run(
        [sys.executable, "-c", script, ",".join(HEAVY)],
        capture_output=True, text=True, cwd=ROOT, timeout=300,
    )  # fmt: skip


def test_core_works_with_the_heavy_extras_blocked() -> None:
    proc = _run_without_heavy(
        """
        import numpy as np

        import xembody
        import xembody.cli, xembody.collect, xembody.diagnose, xembody.interchange
        import xembody.rlds, xembody.validate
        from xembody.normalize.actions import actions_from_joints
        from xembody.normalize.state import state_from_joints
        from xembody.robots import load_registry
        from xembody.robots.kinematics import kinematics_for

        registry = load_registry()
        for name in ("panda", "ur5e"):
            config = registry[name]
            q = np.zeros((3, config.dof))
            state = state_from_joints(config, q, np.zeros((3, len(config.gripper.joint_names))))
            assert state.shape == (3, 8), state.shape
            assert kinematics_for(config).fk(q).shape == (3, 4, 4)
        parser = xembody.cli.build_parser()  # every subcommand registered
        parser.parse_args(["validate", "--raw", "somewhere"])
        print("OK", sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED))
        """
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "OK []"


def test_a_heavy_path_fails_with_import_error_when_blocked() -> None:
    """The blocker is real: the TFDS reader cannot load without [rlds]."""
    proc = _run_without_heavy(
        """
        from xembody.validate.readers.tfds import load_dataset
        try:
            load_dataset("xdemo/all", "/nonexistent")
        except ImportError as exc:
            print("ImportError", exc)
        """
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("ImportError blocked heavy module 'tensorflow")


def _imported_top_level_modules() -> set[str]:
    found: set[str] = set()
    for path in (ROOT / "xembody").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                found.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return found - set(sys.stdlib_module_names) - {"xembody"}


#: import name -> distribution name, where they differ
DISTRIBUTION = {
    "PIL": "pillow", "cv2": "opencv-python", "yaml": "pyyaml", "absl": "absl-py",
    "tensorflow": "tensorflow-cpu", "tensorflow_datasets": "tensorflow-datasets",
    "gymnasium_robotics": "gymnasium-robotics", "apache_beam": "apache-beam",
}  # fmt: skip


def test_every_imported_package_is_declared() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    declared = {
        spec.split(";")[0].split("[")[0].split("=")[0].split("<")[0].split(">")[0].strip().lower()
        for group in [project["dependencies"], *project["optional-dependencies"].values()]
        for spec in group
    }
    missing = {
        module
        for module in _imported_top_level_modules()
        if DISTRIBUTION.get(module, module).lower().replace("_", "-") not in declared
    }
    assert missing == set(), f"imported but not declared in pyproject.toml: {sorted(missing)}"
    assert {"sim", "rlds", "torch", "all"} <= set(project["optional-dependencies"])
    core = " ".join(project["dependencies"])
    for heavy in ("tensorflow", "torch", "robosuite", "mujoco"):
        assert heavy not in core
