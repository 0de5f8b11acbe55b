"""``xembody ingest`` refuses what ``xembody build`` refuses, before it writes anything.

One real panda Lift episode, recorded by ``xembody collect`` (session fixture), is re-written in
each source format (robomimic, plain HDF5, NPZ, LeRobot v3) with one fault each: degrees instead
of radians, millimetres, NaN, Inf, a wrong shape, non-monotonic timestamps, a gripper out of
range, a TCP outside the reach (a prismatic rail in millimetres: the only way out of the reach
sphere; panda-on-a-rail is registered from example-robot-data's panda URDF) and a joint jump.

Every faulty recording runs through the CLI in-process (:func:`xembody.cli.main`) and must give
exit status 2, one ``error:`` line naming the input file, the episode, the field and the step (and
the unit hint where there is one), no traceback, and leave the output folder and the inputs
exactly as they were (hash snapshot; the output folder already holds a good ingest). The same
episode without a fault ingests in every format, and ``--on-bad-recording quarantine`` writes the
good episodes and lists the bad ones in ``quarantine.json``.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from xembody.cli import main
from xembody.collect.checks import check_episode, unit_hint
from xembody.collect.recording import Episode, read_recording
from xembody.robots.config import RobotConfig, resolve_urdf
from xembody.robots.registry import load_registry

ROBOT, TASK, RAIL_ROBOT = "panda", "Lift", "railpanda"
STEP = 20  # where the point faults are put (mid-episode: Lift episodes are 38-45 steps)
Arrays = dict[str, Any]


# ----------------------------------------------------------------------------- real episode
@pytest.fixture(scope="session")
def real_episode(tmp_path_factory: pytest.TempPathFactory) -> Episode:
    """One successful panda Lift episode recorded by ``xembody collect`` (no images)."""
    from xembody.collect.collector import CollectConfig, collect
    from xembody.collect.worker import WorkerOptions

    out = tmp_path_factory.mktemp("collected")
    options = WorkerOptions(cameras=(), failure_fraction=0.0, record_sim_state=False)
    config = CollectConfig(
        tasks=(TASK,), robots=(ROBOT,), episodes=1, sessions=1, workers=1, out=str(out),
        options=options, seed=21,
    )  # fmt: skip
    assert collect(config, progress=False).recorded == 1
    (episode,) = read_recording(out / ROBOT / TASK / "session_0.h5", images=False, sim=False)
    return episode


@pytest.fixture(scope="session")
def rail_registry(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A user registry with ``railpanda``: the panda on a prismatic x rail (0..0.5 m)."""
    from xembody.robots.register import register_robot

    folder = tmp_path_factory.mktemp("rail")
    text = resolve_urdf("package:example-robot-data/panda_description/urdf/panda.urdf").read_text()
    rail = (
        '<link name="rail_base"/>\n  <joint name="rail" type="prismatic">\n'
        '    <parent link="rail_base"/><child link="panda_link0"/><axis xyz="1 0 0"/>\n'
        '    <limit lower="0" upper="0.5" effort="100" velocity="0.5"/>\n  </joint>\n  '
    )
    first_link = text.index("<link")
    (folder / "rail_panda.urdf").write_text(text[:first_link] + rail + text[first_link:])
    register_robot(
        RAIL_ROBOT, urdf=folder / "rail_panda.urdf", base_link="rail_base", ee_link="panda_hand",
        gripper_joints=["panda_finger_joint1"], gripper_width=(0.0, 0.08),
        registry=folder / "registry.json",
    )  # fmt: skip
    return folder / "registry.json"


def source_of(episode: Episode, config: RobotConfig, rail: bool = False) -> Arrays:
    """The real episode as plain source arrays (joint names included), for ``config``."""
    q = episode.joint_positions.copy()
    names = list(episode.meta.joint_names)
    if rail:
        q = np.concatenate([np.full((q.shape[0], 1), 0.25), q], axis=1)
        names = ["rail", *names]
    grip = episode.gripper_qpos[:, : len(config.gripper.joint_names)].copy()
    return {
        "joint_positions": q,
        "joint_names": names,
        "gripper_qpos": grip,
        "gripper_names": list(config.gripper.joint_names),
        "timestamps": episode.timestamps.copy(),
        "actions": episode.raw_action.copy(),
        "reward": episode.reward.copy(),
    }


# ----------------------------------------------------------------------------- the writers
def write_robomimic(folder: Path, a: Arrays) -> tuple[Path, str]:
    path = folder / "demos.hdf5"
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["env_args"] = json.dumps({"env_kwargs": {"control_freq": 20}})
        obs = data.create_group("demo_0/obs")
        obs["robot0_joint_pos"] = a["joint_positions"]
        obs["robot0_joint_pos"].attrs["joint_names"] = a["joint_names"]
        obs["robot0_gripper_qpos"] = a["gripper_qpos"]
        data["demo_0/actions"] = a["actions"]
        data["demo_0/rewards"] = a["reward"]
    return path, "data/demo_0"


def write_hdf5(folder: Path, a: Arrays, groups: int = 1) -> tuple[Path, str]:
    path = folder / "demos.h5"
    with h5py.File(path, "w") as f:
        f.attrs["task"] = TASK
        for k in range(groups):
            g = f.create_group(f"episode_{k}")
            for key in ("joint_positions", "gripper_qpos", "timestamps", "actions", "reward"):
                g[key] = a[key]
            g["joint_names"] = np.array(a["joint_names"], dtype=h5py.string_dtype())
    return path, "episode_0"


def write_npz(folder: Path, a: Arrays) -> tuple[Path, str]:
    path = folder / "episode.npz"
    keys = ("joint_positions", "gripper_qpos", "timestamps", "actions", "reward")
    np.savez(path, task=TASK, joint_names=np.array(a["joint_names"]), **{k: a[k] for k in keys})
    return path, str(path)


def write_lerobot(folder: Path, a: Arrays) -> tuple[Path, str]:
    """A LeRobot v3 dataset: joints and gripper joints in ``observation.state``, by name."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from xembody.interchange import lerobot_format as lr

    root = folder / "lerobot"
    state = np.concatenate([a["joint_positions"], a["gripper_qpos"]], axis=1).astype(np.float32)
    names = a.get("state_names", [*a["joint_names"], *a["gripper_names"]])
    steps, width = state.shape
    features = {
        "observation.state": {"dtype": "float32", "shape": [width], "names": names},
        "action": {"dtype": "float32", "shape": [a["actions"].shape[1]], "names": None},
        "next.reward": {"dtype": "float32", "shape": [1], "names": None},
        **lr.DEFAULT_FEATURES,
    }
    columns = {
        "observation.state": state,
        "action": a["actions"].astype(np.float32),
        "next.reward": a["reward"].astype(np.float32),
        "timestamp": a["timestamps"].astype(np.float32),
        "frame_index": np.arange(steps),
        "episode_index": np.zeros(steps, dtype=np.int64),
        "index": np.arange(steps),
        "task_index": np.zeros(steps, dtype=np.int64),
    }
    lr.write_frames(root / lr.DATA_PATH.format(chunk_index=0, file_index=0), features, columns)
    lr.write_tasks(root / lr.TASKS_PATH, ["lift the cube"])
    episodes = root / lr.EPISODES_PATH.format(chunk_index=0, file_index=0)
    episodes.parent.mkdir(parents=True)
    row = {"episode_index": 0, "tasks": ["lift the cube"], "length": steps,
           "data/chunk_index": 0, "data/file_index": 0,
           "dataset_from_index": 0, "dataset_to_index": steps}  # fmt: skip
    pq.write_table(pa.Table.from_pylist([row]), episodes)
    info = {"codebase_version": "v3.0", "robot_type": "panda", "fps": 20, "features": features,
            "data_path": lr.DATA_PATH}  # fmt: skip
    lr.write_json(root / lr.INFO_PATH, info)
    return root, "episode 0"


WRITERS: dict[str, Callable[[Path, Arrays], tuple[Path, str]]] = {
    "robomimic": write_robomimic,
    "hdf5": write_hdf5,
    "npz": write_npz,
    "lerobot": write_lerobot,
}


# ------------------------------------------------------------------------------- the faults
def degrees(a: Arrays) -> None:
    a["joint_positions"] = np.degrees(a["joint_positions"])


def millimetres(a: Arrays) -> None:
    a["joint_positions"] = a["joint_positions"] * 1000.0


def nan(a: Arrays) -> None:
    a["joint_positions"][STEP, 2] = np.nan


def inf(a: Arrays) -> None:
    a["gripper_qpos"][STEP, 0] = np.inf


def short_gripper(a: Arrays) -> None:
    a["gripper_qpos"] = a["gripper_qpos"][:-3]


def too_few_names(a: Arrays) -> None:
    a["state_names"] = [*a["joint_names"], *a["gripper_names"]][:-1]


def timestamps_back(a: Arrays) -> None:
    t = a["timestamps"]
    t[STEP], t[STEP + 1] = t[STEP + 1], t[STEP]


def gripper_mm(a: Arrays) -> None:
    a["gripper_qpos"] = a["gripper_qpos"] * 1000.0


def rail_mm(a: Arrays) -> None:
    a["joint_positions"][:, 0] *= 1000.0


def jump(a: Arrays) -> None:
    a["joint_positions"][STEP:, 0] += 1.0  # panda_joint1: 1 rad in 0.05 s, inside its limits


TS_FIELD = (
    rf"field timestamps: not increasing at index {STEP + 1}: .* expected strictly increasing times"
)
# (fault, formats, robot, fault function, expected regexes of the error line besides the input)
FAULTS: list[tuple[str, tuple[str, ...], str, Callable[[Arrays], None], tuple[str, ...]]] = [
    ("degrees", tuple(WRITERS), ROBOT, degrees,
     (r"joint limits: panda_joint\d = [-+]\d+\.\d+ rad at step \d+ outside",
      r"looks like degrees: convert to radians")),
    ("millimetres", tuple(WRITERS), ROBOT, millimetres,
     (r"joint limits: panda_joint\d = [-+]\d+\.\d+ rad at step \d+ outside",
      r"looks like millimetres")),
    ("nan", tuple(WRITERS), ROBOT, nan,
     (rf"field 'joint_positions': expected finite numbers, found NaN or inf at sample {STEP}",)),
    ("inf", ("robomimic", "hdf5", "npz"), ROBOT, inf,
     (rf"field 'gripper_qpos': expected finite numbers, found NaN or inf at sample {STEP}",)),
    ("inf", ("lerobot",), ROBOT, inf,  # LeRobot: the gripper joints are joint columns
     (rf"field 'joint_positions': expected finite numbers, found NaN or inf at sample {STEP}",)),
    ("shape", ("robomimic", "hdf5", "npz"), ROBOT, short_gripper,
     (r"field 'gripper_qpos': expected \d+ rows \(one per joint_positions sample\), found \d+",)),
    ("shape", ("lerobot",), ROBOT, too_few_names,
     (r"field 'joint_names': 8 names for 9 joint_positions columns",)),
    ("timestamps", ("hdf5", "npz", "lerobot"), ROBOT, timestamps_back, (TS_FIELD,)),
    ("gripper", tuple(WRITERS), ROBOT, gripper_mm,
     (r"gripper_qpos: finger_joint1 = \+\d+\.\d+ at step \d+ outside",
      r"looks like millimetres: convert to metres")),
    ("reach", tuple(WRITERS), RAIL_ROBOT, rail_mm,
     (r"joint limits: rail = \+250\.0000 m at step 0 outside \[\+0\.0000, \+0\.5000\]",
      r"looks like millimetres: convert to metres",
      r"workspace: TCP at \(\+250\.\d+, .*\) m at step 0, 250\.\d+ m from the base, outside the "
      r"robot's reach 1\.9\d+ m")),
    ("jump", tuple(WRITERS), ROBOT, jump,
     (rf"joint jump: panda_joint1 moves (0\.99|1\.00)\d\d rad from step {STEP - 1} to {STEP} \(0\.05 s\); its "
      r"velocity limit 2\.175 rad/s \(URDF\) allows at most 0\.346\d rad",)),
]  # fmt: skip
CASES = [(f"{fmt}-{name}", fmt, robot, fault, expected)
         for name, formats, robot, fault, expected in FAULTS for fmt in formats]  # fmt: skip


# ----------------------------------------------------------------------------------- helpers
def snapshot(*roots: Path) -> dict[str, str]:
    """``{path: sha256 | "dir"}`` of everything under ``roots`` (roots included)."""
    out: dict[str, str] = {}
    for root in roots:
        out[str(root)] = "dir"
        for p in sorted(root.rglob("*")):
            out[str(p)] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[object, str, str]:
    try:
        code: object = main(argv)
    except SystemExit as exc:
        code = exc.code
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def error_line(code: object, out: str, err: str) -> str:
    """The one ``error:`` line of a refused run (exit 2, no traceback)."""
    assert code == 2, (code, out, err)
    assert "Traceback" not in out + err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines and lines[-1].startswith("error: "), err
    assert [line for line in lines if line.startswith("error:")] == [lines[-1]], err
    return lines[-1]


def ingest_argv(robot: str, fmt: str, source: Path, out: Path, *extra: str) -> list[str]:
    argv = ["ingest", "--robot", robot, "--format", fmt, "--input", str(source), "--raw", str(out)]
    return [*argv, "--task", TASK, *extra]


@pytest.fixture(scope="session")
def good_out(real_episode: Episode, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An output folder holding one good ingest of the real episode (``session_0.h5``)."""
    from xembody.interchange.ingest import ingest

    folder = tmp_path_factory.mktemp("good")
    path, _ = write_hdf5(folder, source_of(real_episode, load_registry()[ROBOT]))
    ingest(ROBOT, "hdf5", path, folder / "raw", task=TASK)
    return folder / "raw"


# ------------------------------------------------------------------------------------- tests
def test_corpus_is_large_and_covers_every_format_and_fault() -> None:
    assert len(CASES) >= 12 and len({c[0] for c in CASES}) == len(CASES)
    covered: dict[str, set[str]] = {}
    for case, fmt, *_ in CASES:
        covered.setdefault(case.split("-", 1)[1], set()).add(fmt)
    assert covered.pop("timestamps") == {"hdf5", "npz", "lerobot"}  # robomimic has no times
    assert sorted(covered) == sorted(
        ("degrees", "millimetres", "nan", "inf", "shape", "gripper", "reach", "jump")
    )
    assert all(formats == set(WRITERS) for formats in covered.values()), covered


@pytest.mark.parametrize(
    ("case", "fmt", "robot", "fault", "expected"), CASES, ids=[c[0] for c in CASES]
)
def test_faulty_recording_refused_nothing_written(
    case: str, fmt: str, robot: str, fault: Callable[[Arrays], None], expected: tuple[str, ...],
    real_episode: Episode, rail_registry: Path, good_out: Path, tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    import re

    config = load_registry(rail_registry)[robot]
    arrays = source_of(real_episode, config, rail=robot == RAIL_ROBOT)
    fault(arrays)
    src = tmp_path / "src"
    src.mkdir()
    source, episode = WRITERS[fmt](src, arrays)
    out = tmp_path / "raw"
    shutil.copytree(good_out, out)
    before = snapshot(tmp_path)
    argv = ingest_argv(robot, fmt, source, out, "--registry", str(rail_registry))
    line = error_line(*run_cli(argv, capsys))
    assert str(source) in line and episode in line, line
    for pattern in expected:
        assert re.search(pattern, line), (pattern, line)
    assert "nothing was written" in line
    assert snapshot(tmp_path) == before  # no new file, output and input unchanged


@pytest.mark.parametrize("fmt", list(WRITERS))
def test_the_real_episode_ingests_in_every_format(
    fmt: str, real_episode: Episode, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = load_registry()[ROBOT]
    assert check_episode(config, real_episode) == []
    source, _ = WRITERS[fmt](tmp_path, source_of(real_episode, config))
    code, _, err = run_cli(ingest_argv(ROBOT, fmt, source, tmp_path / "raw"), capsys)
    assert code == 0, err
    (episode,) = read_recording(tmp_path / "raw" / ROBOT / TASK / "session_0.h5")
    assert check_episode(config, episode) == []
    atol = 1e-6 if fmt == "lerobot" else 0.0  # LeRobot stores float32
    np.testing.assert_allclose(episode.joint_positions, real_episode.joint_positions, atol=atol)


def test_quarantine_writes_the_good_lists_the_bad(
    real_episode: Episode, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = load_registry()[ROBOT]
    good, bad = source_of(real_episode, config), source_of(real_episode, config)
    degrees(bad)
    path = tmp_path / "demos.h5"
    with h5py.File(path, "w") as f:
        for k, arrays in enumerate((good, bad, good)):
            g = f.create_group(f"episode_{k}")
            for key in ("joint_positions", "gripper_qpos", "timestamps", "actions", "reward"):
                g[key] = arrays[key]
            g["joint_names"] = np.array(arrays["joint_names"], dtype=h5py.string_dtype())
    out = tmp_path / "raw"
    # the default policy refuses the file and names the bad group
    line = error_line(*run_cli(ingest_argv(ROBOT, "hdf5", path, out), capsys))
    assert f"{path}, episode_1: joint limits: panda_joint" in line and "more bad" not in line
    assert not out.exists()
    code, stdout, err = run_cli(
        ingest_argv(ROBOT, "hdf5", path, out, "--on-bad-recording", "quarantine"), capsys
    )
    assert code == 0, err
    assert "ingested 2 episodes" in stdout and "quarantined 1 bad episode(s)" in stdout
    episodes = list(read_recording(out / ROBOT / TASK / "session_0.h5"))
    assert [e.meta.episode_id for e in episodes] == [0, 1]
    for episode in episodes:
        np.testing.assert_array_equal(episode.joint_positions, real_episode.joint_positions)
        assert check_episode(config, episode) == []
    report = json.loads((out / "quarantine.json").read_text())
    assert (report["robot"], report["num_ingested"], report["num_quarantined"]) == (ROBOT, 2, 1)
    (entry,) = report["episodes"]
    assert entry["file_path"] == str(path) and entry["embodiment"] == ROBOT
    assert (entry["episode"], entry["episode_id"]) == ("episode_1", 1)
    assert entry["reasons"][0].startswith("joint limits: panda_joint")
    assert "looks like degrees: convert to radians" in entry["reasons"][0]
    assert sorted(p.name for p in out.iterdir()) == [ROBOT, "quarantine.json"]  # no temp file


def test_quarantine_lists_an_unreadable_file_and_refuses_all_bad(
    real_episode: Episode, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = load_registry()[ROBOT]
    src = tmp_path / "src"
    src.mkdir()
    write_npz(src, source_of(real_episode, config))
    (src / "broken.npz").write_bytes(b"not an npz archive")
    out = tmp_path / "raw"
    code, _, err = run_cli(
        ingest_argv(ROBOT, "npz", src, out, "--on-bad-recording", "quarantine"), capsys
    )
    assert code == 0, err
    (entry,) = json.loads((out / "quarantine.json").read_text())["episodes"]
    assert entry["file_path"] == str(src / "broken.npz") and entry["episode_id"] is None
    assert "cannot open as NPZ" in entry["reasons"][0]
    # nothing good at all: refused, nothing written, even with quarantine
    (src / "episode.npz").unlink()
    before = snapshot(tmp_path)
    argv = ingest_argv(ROBOT, "npz", src, tmp_path / "raw2", "--on-bad-recording", "quarantine")
    line = error_line(*run_cli(argv, capsys))
    assert "no good episodes" in line and "broken.npz" in line
    assert snapshot(tmp_path) == before


def test_simulator_overshoot_gets_no_unit_hint(real_episode: Episode) -> None:
    """A few hundredths of a radian past a limit (as robosuite episodes reach) is no unit error;
    the same joints in degrees or a rail in millimetres are."""
    config = load_registry()[ROBOT]
    limits = np.asarray(config.joint_limits)
    q = real_episode.joint_positions.copy()
    q[STEP, 3] = limits[3, 1] + 0.03
    assert unit_hint(q, limits[:, 0], limits[:, 1], "revolute", 0.01) == ""
    degrees = np.degrees(real_episode.joint_positions)
    hint = unit_hint(degrees, limits[:, 0], limits[:, 1], "revolute", 0.01)
    assert hint == "; looks like degrees: convert to radians"
    rail = np.full((5, 1), 250.0)
    hint = unit_hint(rail, np.array([0.0]), np.array([0.5]), "prismatic", 0.01)
    assert hint == "; looks like millimetres: convert to metres"
