"""``xembody trace``: one policy trained as the diagnostic trains it, its rollouts written step by
step, and the grasp each rollout made summarised."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from xembody.diagnose.failures import OUTCOMES
from xembody.diagnose.trace import grasp_summary


def test_grasp_summary_measures_the_first_close() -> None:
    T = 6
    tcp = np.zeros((T + 1, 3))
    tcp[:, 2] = [0.10, 0.08, 0.05, 0.04, 0.06, 0.09, 0.12]  # down to the cube, then up
    obj = np.zeros((T + 1, 3))
    obj[:, 0] = 0.003
    obj[:, 2] = [0.02, 0.02, 0.02, 0.02, 0.02, 0.03, 0.05]
    action = np.zeros((T, 7))
    action[:, 6] = [1, 1, 0, 0, 0, 1]  # closes at step 2, re-opens at step 5
    action[4:, 2] = 0.5  # "up" from step 4
    width = np.array([0.08, 0.08, 0.06, 0.04, 0.04, 0.04, 0.06])
    trace = {"tcp": tcp, "object": obj, "action": action, "width": width}
    s = grasp_summary(trace)
    assert s == {
        "offset_mm": [3.0, 0.0, -30.0], "lift_after": 2, "width_at_lift_mm": 40.0,
        "reopened": True, "dive_mm": 10.0, "slide_mm": 30.0, "object_rise_mm": 10.0,
    }  # fmt: skip
    never = {**trace, "action": np.ones((T, 7))}
    assert grasp_summary(never) is None
    # pointing down (180 deg about x: the TCP's y is canonical -y), the TCP 2 mm off the object
    # towards canonical -y is 2 mm towards the right jaw: aim y = +2 in the TCP's frame
    obj_y = obj.copy()
    obj_y[:, 1] = 0.002
    down = np.tile([1.0, 0.0, 0.0, 0.0], (T + 1, 1))
    aimed = grasp_summary({**trace, "object": obj_y, "quat": down})
    assert aimed is not None and aimed["aim_mm"] == [-3.0, 2.0, -30.0]
    assert aimed["offset_mm"] == [3.0, 2.0, -30.0] and "yaw_deg" not in aimed
    # the cube turned 10 deg about z: the closing axis is 10 deg off its face, the other way
    turned = np.tile([0.0, 0.0, np.sin(np.radians(5.0)), np.cos(np.radians(5.0))], (T + 1, 1))
    yawed = grasp_summary({**trace, "quat": down, "object_quat": turned})
    assert yawed is not None and yawed["yaw_deg"] == -10.0


def test_trace_cli_writes_every_step(
    data_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from xembody.cli import main

    args = ["trace", "--robot", "panda", "--robots", "panda,ur5e", "--data-dir", str(data_dir),
            "--steps", "20", "--eval-rollouts", "2", "--workers", "1", "--out", str(tmp_path)]  # fmt: skip
    assert main(args) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith("pooled policy on panda: ")
    assert f"traces in {tmp_path / 'traces.json'}" in captured.out
    traces = json.loads((tmp_path / "traces.json").read_text())
    assert [t["rollout"] for t in traces] == [0, 1]
    for t in traces:
        steps = len(t["action"])
        assert steps > 0 and len(t["tcp"]) == len(t["object"]) == len(t["width"]) == steps + 1
        assert len(t["quat"]) == len(t["object_quat"]) == steps + 1 and t["outcome"] in OUTCOMES
        assert t["success"] == (t["outcome"] == "success")
    assert "trace panda: 100% (2/2 rollout)" in captured.err  # not a terminal: tenths
    assert main([*args[:2], "pandaa", *args[3:]]) == 2
    assert "unknown embodiment 'pandaa'" in capsys.readouterr().err
