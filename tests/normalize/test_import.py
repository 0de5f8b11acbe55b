"""``import xembody.normalize`` stays light: kinematics (torch) load only when first used."""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("tensorflow", "robosuite", "mujoco", "torch", "tensorflow_datasets")


def test_import_normalize_is_light() -> None:
    code = (
        "import sys, json, xembody.normalize as n; "
        "n.actions_from_poses, n.StatisticsAccumulator, n.Normalizer; "
        f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == []


def test_public_names_are_exported() -> None:
    import xembody.normalize as n

    for name in n.__all__:
        assert hasattr(n, name), name
    assert len(set(n.__all__)) == len(n.__all__)
