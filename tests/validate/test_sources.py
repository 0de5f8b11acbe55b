"""The same checks on the other two sources: a LeRobot export and raw recordings.

Both reuse the session's small raw directory (2 robots x 2 sessions x 2 episodes of 30 steps) and
its ``xdemo/all`` build (``conftest.py``). Each source passes clean, reports what it lacks as
``n/a``, and names an injected fault through the same check that names it on a TFDS build.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from validate_recordings import NAME, TASK, copy_with_joint_beyond_limit

from xembody.collect.recording import recording_path
from xembody.validate import ValidationReport, validate_lerobot, validate_raw
from xembody.validate.run import check_ids


def _severity(report: ValidationReport, check: str) -> set[str]:
    return {f.severity for f in report.select(check)}


@pytest.fixture(scope="module")
def export(clean: tuple[Path, ValidationReport], tmp_path_factory: pytest.TempPathFactory) -> Path:
    from xembody.interchange.lerobot_export import export_lerobot

    out = tmp_path_factory.mktemp("validate_lerobot") / "export"
    export_lerobot(NAME, out, data_dir=clean[0], split="all")
    return out


def test_lerobot_export_passes_the_shared_checks(
    export: Path, clean: tuple[Path, ValidationReport]
) -> None:
    report = validate_lerobot(export)
    assert report.ok, report.table(verbose=False)
    assert report.source == "lerobot" and report.warnings == ()
    assert report.episodes == clean[1].episodes and report.steps == clean[1].steps
    assert {f.check for f in report.findings} == set(check_ids())
    na = {f.check for f in report.not_applicable}
    assert na == {"structure.features", "structure.statistics", "structure.oxe_stats"}
    assert "TFDS feature spec" in report.select("structure.features")[0].message
    for check in ("structure.flags", "structure.splits", "structure.terminal", "physics.fk",
                  "physics.actions", "physics.integration", "numbers.quaternion",
                  "structure.images", "cross.gripper_gap"):  # fmt: skip
        assert _severity(report, check) == {"info"}, check
    assert report.select("physics.fk", "panda")[0].value["max_pos_err_m"] < 1e-6
    assert "n/a" in report.table() and "3 not applicable" in report.table()


def test_lerobot_faults_are_named(export: Path, tmp_path: Path) -> None:
    """A shifted state and an episode in two splits: physics.fk and structure.splits say so."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    bad = tmp_path / "bad"
    shutil.copytree(export, bad)
    meta_path = bad / "meta" / "xembody.json"
    meta = json.loads(meta_path.read_text())
    meta["splits"]["val"] = [*meta["splits"]["val"], meta["splits"]["train"][0]]
    meta_path.write_text(json.dumps(meta))
    (data,) = sorted((bad / "data").glob("chunk-*/file-*.parquet"))
    table = pq.read_table(data)
    state = np.asarray(table.column("observation.state").to_pylist(), dtype=np.float32)
    episode = np.asarray(table.column("episode_index").to_pylist())
    state[episode == 0, 2] += 0.01  # 1 cm up on every frame of episode 0
    column = table.schema.get_field_index("observation.state")
    values = pa.array(list(state), type=table.schema.field(column).type)
    pq.write_table(table.set_column(column, table.schema.field(column), values), data)

    report = validate_lerobot(bad)
    assert not report.ok
    errors = {(f.check, f.embodiment) for f in report.errors}
    assert ("structure.splits", "all") in errors
    assert ("physics.fk", "panda") in errors and ("physics.fk", "ur5e") not in errors
    assert "in both train and val" in report.select("structure.splits")[0].message


def test_raw_recordings_pass_and_report_what_they_lack(raw: Path) -> None:
    report = validate_raw(raw)
    assert report.ok, report.table(verbose=False)
    assert report.source == "raw"
    assert report.episodes == {"panda": 4, "ur5e": 4}
    assert report.steps == {
        "panda": 116,
        "ur5e": 116,
    }  # 30-step recordings without final/: 29 stored
    na = {f.check for f in report.not_applicable}
    assert na == {
        "structure.features", "structure.statistics", "structure.oxe_stats", "structure.splits",
        "structure.flags", "structure.terminal", "structure.metadata", "numbers.quaternion",
        "physics.fk", "physics.actions", "physics.integration",
    }  # fmt: skip
    fk = report.select("physics.fk")[0]
    assert fk.message.startswith("not applicable: a raw source has no state stored apart")
    for check in ("structure.readable", "structure.language", "structure.images",
                  "physics.joint_limits", "physics.workspace", "physics.gripper",
                  "physics.timestamps", "numbers.clipping", "cross.action_sign",
                  "cross.gripper_gap"):  # fmt: skip
        assert _severity(report, check) == {"info"}, check


def test_raw_faults_are_named(raw: Path, tmp_path: Path) -> None:
    """A joint past its limit (no build, no quarantine in the way) and an unreadable episode."""
    import h5py

    raw2 = copy_with_joint_beyond_limit(raw, tmp_path / "raw")
    with h5py.File(recording_path(raw2, "ur5e", TASK, 1), "r+") as f:
        f["episode_1/timestamps"][3] = np.nan

    report = validate_raw(raw2)
    errors = {(f.check, f.embodiment): f.message for f in report.errors}
    assert set(errors) == {("physics.joint_limits", "panda"), ("structure.readable", "all")}
    assert errors[("physics.joint_limits", "panda")].startswith(
        "1 joint(s) beyond the URDF limits: panda_joint7 = +2.9973 outside [-2.8973, +2.8973] at "
        f"panda/{TASK}/session_0/episode_0 step 12"
    )
    assert "session_1.h5, episode_1" in errors[("structure.readable", "all")]
    assert report.episodes == {"panda": 4, "ur5e": 3}  # the others are still checked


def test_cli_sources(
    raw: Path,
    export: Path,
    clean: tuple[Path, ValidationReport],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from xembody.cli import main

    total = sum(clean[1].episodes.values())
    lerobot = ["export", "lerobot", NAME, "--out", str(tmp_path / "lr"), "--data-dir",
               str(clean[0]), "--split", "all"]  # fmt: skip
    assert main(lerobot) == 0
    lines = capsys.readouterr().err.splitlines()  # not a terminal: one line per tenth
    for stage in ("reading", "writing"):
        shown = [line for line in lines if line.startswith(f"export lerobot: {stage}: ")]
        assert shown[-1].startswith(f"export lerobot: {stage}: 100% ({total}/{total} ep) ")
        assert len(shown) == min(total, 10), lines

    assert main(["validate", "--raw", str(raw), "--problems-only"]) == 0
    captured = capsys.readouterr()
    assert "-> OK" in captured.out
    lines = captured.err.splitlines()  # not a terminal: one line per tenth
    reading = [line for line in lines if line.startswith("validate: reading: ")]
    checking = [line for line in lines if line.startswith("validate: checking: ")]
    n = len(check_ids())
    assert len(reading) == 8 and reading[-1].startswith("validate: reading: 100% (8/8 ep) ")
    assert len(checking) == 10 and checking[-1].startswith(f"validate: checking: 100% ({n}/{n} ")
    assert len(lines) == 18, captured.err
    assert main(["validate", "--lerobot", str(export), "--problems-only", "--no-progress"]) == 0
    assert capsys.readouterr().err == ""
    assert main(["validate"]) == 2
    assert "expected exactly one of NAME" in capsys.readouterr().err
    assert main(["validate", "xdemo/all", "--raw", str(raw)]) == 2
    assert "found NAME and --raw" in capsys.readouterr().err
    assert main(["validate", "--lerobot", str(raw)]) == 2
    assert "not a LeRobot dataset" in capsys.readouterr().err
