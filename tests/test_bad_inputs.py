"""The bad-input corpus: every kind of bad input the CLI can meet, in one table.

Each case is (id, argv, expected substrings of the error). For each one: exit status 2; the last
non-empty line of stderr is one ``error:`` line naming the file (where there is one) and the field;
no traceback anywhere; and nothing written or changed: the registry, the inputs, the output and
data directories and the working directory hash the same before and after (an output directory
that did not exist still does not exist).

Cases run in-process through :func:`xembody.cli.main` (a subprocess per case would cost seconds of
imports); three of them also run as real ``python -m xembody`` processes. URDF and registry files
come from ``tests/robots/bad_inputs``; recordings and the remaining files are generated from good
ones into a module-scoped corpus directory.
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from xembody.cli import main
from xembody.rlds.version import XDEMO_VERSION
from xembody.robots import registry as registry_module
from xembody.robots.register import register_robot
from xembody.robots.registry import load_registry, read_registry_file

BAD = Path(__file__).parent / "robots" / "bad_inputs"
GOOD_URDF = BAD / "good_arm.urdf"
SESSION = "panda/lift/session_0.h5"
#: Registered in the corpus's user registry ($XEMBODY_REGISTRY for every case).
USER_ROBOTS = ("toy_a", "toy_b", "toy_c")

REG = "robots register toy_new --gripper-width 0 0.08"
GOOD = f"{REG} --urdf {{bad}}/good_arm.urdf"

# (case id, argv with {placeholders}, expected substrings of the error line)
CASES: list[tuple[str, str, tuple[str, ...]]] = [
    # ---------------------------------------------------------------------------- URDF files
    ("urdf-malformed-xml", f"{REG} --urdf {{bad}}/malformed.urdf --ee-link tool", ("malformed.urdf:65", "malformed XML")),
    ("urdf-empty-file", f"{REG} --urdf {{bad}}/empty.urdf --ee-link tool", ("empty.urdf", "file is empty")),
    ("urdf-unknown-ee-link", f"{GOOD} --ee-link tol", ("good_arm.urdf", "ee_link 'tol'", "did you mean 'tool'")),
    ("urdf-unknown-base-link", f"{GOOD} --ee-link tool --base-link bse", ("good_arm.urdf", "base_link 'bse'", "did you mean 'base'")),
    ("urdf-links-not-connected", f"{REG} --urdf {{bad}}/not_connected.urdf --ee-link island_ee --base-link base", ("not_connected.urdf", "ee_link 'island_ee'", "not connected")),
    ("urdf-nan-limits", f"{REG} --urdf {{bad}}/nan_limits.urdf --ee-link tool", ("nan_limits.urdf:26", "joint 'j3'", "<limit> lower", "NaN")),
    ("urdf-inverted-limits", f"{REG} --urdf {{bad}}/inverted_limits.urdf --ee-link tool", ("inverted_limits.urdf:33", "joint 'j4'", "inverted limits")),
    ("urdf-missing-limits", f"{REG} --urdf {{bad}}/missing_limits.urdf --ee-link tool", ("missing_limits.urdf:19", "joint 'j2'", "missing <limit")),
    ("urdf-duplicate-joint-names", f"{REG} --urdf {{bad}}/duplicate_joint.urdf --ee-link tool", ("duplicate_joint.urdf:33", "duplicate joint name 'j2'")),
    ("urdf-zero-dof", f"{REG} --urdf {{bad}}/zero_dof.urdf --ee-link tool", ("zero_dof.urdf", "zero DoF", "base_link 'base'")),
    ("urdf-file-missing", f"{REG} --urdf {{bad}}/nope.urdf --ee-link tool", ("nope.urdf", "not found")),
    ("urdf-wrong-root-element", f"{REG} --urdf {{c}}/root_sdf.urdf --ee-link tool", ("root_sdf.urdf:2", "root element is <sdf>", "expected <robot>")),
    ("urdf-is-a-directory", f"{REG} --urdf {{bad}} --ee-link tool", ("bad_inputs", "is a directory")),
    ("urdf-unknown-gripper-joint", f"{GOOD} --ee-link tool --gripper-joints finger", ("good_arm.urdf", "no joint named 'finger'", "did you mean 'finger_joint'")),
    # ------------------------------------------------------------------------ registry files
    ("registry-not-json", "robots list --registry {bad}/registry_not_json.json", ("registry_not_json.json", "not valid JSON", "line 1, column 64")),
    ("registry-wrong-schema", "robots list --registry {bad}/registry_wrong_schema.json", ("registry_wrong_schema.json", "field 'schema'", "expected version 1, found 2")),
    ("registry-duplicate-names", "robots list --registry {bad}/registry_duplicate_names.json", ("registry_duplicate_names.json", "duplicate name 'toy6'")),
    ("registry-missing-field", "robots list --registry {bad}/registry_missing_field.json", ("registry_missing_field.json", "entry 'toy6'", "field 'ee_link'", "missing")),
    ("registry-oxe-name", "robots list --registry {bad}/registry_oxe_name.json", ("registry_oxe_name.json", "entry 'bridge'", "Open X-Embodiment")),
    ("registry-empty-file", "robots list --registry {c}/registry_empty.json", ("registry_empty.json", "registry file is empty", "'schema'")),
    ("registry-not-an-object", "robots list --registry {c}/registry_list.json", ("registry_list.json", "top level", "found list")),
    ("registry-not-utf8", "robots show toy6 --registry {c}/registry_not_utf8.json", ("registry_not_utf8.json", "not UTF-8")),
    ("registry-builtin-name", "robots list --registry {c}/registry_builtin_clash.json", ("registry_builtin_clash.json", "panda", "built-ins")),
    ("registry-broken-for-build", "build --registry {bad}/registry_wrong_schema.json --raw {c}/raw_good --data-dir {out}", ("registry_wrong_schema.json", "field 'schema'")),
    ("registry-register-into-broken", f"{GOOD} --ee-link tool --registry {{bad}}/registry_missing_field.json", ("registry_missing_field.json", "field 'ee_link'")),
    # ------------------------------------------------------- raw recordings: build (default error)
    ("rec-build-truncated", "build --raw {c}/raw_truncated --data-dir {out} --configs panda", (f"raw_truncated/{SESSION}", "truncated", "nothing was written")),
    ("rec-build-nan-joints", "build --raw {c}/raw_nan --data-dir {out} --configs panda", (f"raw_nan/{SESSION}", "episode_1", "field 'joint_positions'", "NaN", "step 3")),
    ("rec-build-wrong-shape", "build --raw {c}/raw_shape --data-dir {out} --configs panda", (f"raw_shape/{SESSION}", "episode_1", "field 'joint_velocities'", "expected shape (6, 7)", "found (6, 3)")),
    ("rec-build-missing-key", "build --raw {c}/raw_missing_key --data-dir {out} --configs panda", (f"raw_missing_key/{SESSION}", "episode_1", "field 'reward'", "missing")),
    ("rec-build-zero-steps", "build --raw {c}/raw_zero_steps --data-dir {out} --configs panda", (f"raw_zero_steps/{SESSION}", "episode_1", "field 'joint_positions'", "zero steps")),
    ("rec-build-one-step", "build --raw {c}/raw_one_step --data-dir {out} --configs panda", (f"raw_one_step/{SESSION}", "episode_1", "length: 1 step(s)")),
    ("rec-build-not-hdf5", "build --raw {c}/raw_not_hdf5 --data-dir {out} --configs panda", (f"raw_not_hdf5/{SESSION}", "not an HDF5 file")),
    ("rec-build-missing-attribute", "build --raw {c}/raw_missing_attr --data-dir {out} --configs panda", (f"raw_missing_attr/{SESSION}", "episode_1", "attribute 'control_hz'", "missing")),
    ("rec-build-joint-limits", "build --raw {c}/raw_joint_limits --data-dir {out} --configs panda", (f"raw_joint_limits/{SESSION}", "episode_1", "joint limits: panda_joint2", "step 2")),
    ("rec-build-no-recordings", "build --raw {c}/raw_none --data-dir {out} --configs panda", ("raw_none", "config 'panda'", "no valid episodes")),
    ("rec-build-pooled-default-data-dir", "build --raw {c}/raw_nan", (f"raw_nan/{SESSION}", "episode_1", "field 'joint_positions'")),
    # ----------------------------------------------------------- raw recordings: collect --replay
    ("rec-replay-truncated", f"collect --replay {{c}}/raw_truncated/{SESSION}", (f"raw_truncated/{SESSION}", "truncated")),
    ("rec-replay-nan-joints", f"collect --replay {{c}}/raw_nan/{SESSION}", (f"raw_nan/{SESSION}", "episode_1", "field 'joint_positions'", "NaN", "step 3")),
    ("rec-replay-wrong-shape", f"collect --replay {{c}}/raw_shape/{SESSION}", (f"raw_shape/{SESSION}", "episode_1", "field 'joint_velocities'", "found (6, 3)")),
    ("rec-replay-missing-key", f"collect --replay {{c}}/raw_missing_key/{SESSION} --episode 1", (f"raw_missing_key/{SESSION}", "episode_1", "field 'reward'", "missing")),
    ("rec-replay-zero-steps", f"collect --replay {{c}}/raw_zero_steps/{SESSION}", (f"raw_zero_steps/{SESSION}", "episode_1", "zero steps")),
    ("rec-replay-missing-file", "collect --replay {c}/nope.h5", ("nope.h5", "recording not found")),
    ("rec-replay-directory", "collect --replay {c}/raw_nan", ("raw_nan", "is a directory")),
    ("rec-replay-unknown-episode", f"collect --replay {{c}}/raw_nan/{SESSION} --episode 7", (f"raw_nan/{SESSION}", "episode_7", "no such episode")),
    # -------------------------------------------------------------------- CLI arguments: collect
    ("cli-collect-episodes-0", "collect --episodes 0 --raw {out}", ("--episodes", "found 0")),
    ("cli-collect-episodes-negative", "collect --episodes -3 --raw {out}", ("--episodes", "found -3")),
    ("cli-collect-episodes-not-int", "collect --episodes abc --raw {out}", ("argument --episodes", "invalid int value: 'abc'")),
    ("cli-collect-workers-0", "collect --workers 0 --raw {out}", ("--workers", "found 0")),
    ("cli-collect-failure-fraction", "collect --failure-fraction 1.5 --raw {out}", ("--failure-fraction", "[0, 1]", "found 1.5")),
    ("cli-collect-sessions-0", "collect --sessions 0 --raw {out}", ("--sessions", "found 0")),
    ("cli-collect-fewer-episodes-than-sessions", "collect --episodes 3 --sessions 5 --raw {out}", ("--episodes", "per session (5)", "found 3")),
    ("cli-collect-seed-negative", "collect --seed -1 --raw {out}", ("--seed", "found -1")),
    ("cli-collect-image-size", "collect --image-size 8 --raw {out}", ("--image-size", "[16, 512]", "found 8")),
    ("cli-collect-unknown-robot", "collect --robots panda,pandaa --raw {out}", ("'pandaa'", "did you mean 'panda'")),
    ("cli-collect-unknown-task", "collect --task Lfit --raw {out}", ("task", "'Lfit'", "did you mean 'Lift'")),
    ("cli-collect-no-robots", "collect --robots , --raw {out}", ("--robots", "at least one robot")),
    ("cli-collect-out-is-a-file", "collect --robots panda --episodes 1 --sessions 1 --raw {c}/root_sdf.urdf/raw", ("--raw", "root_sdf.urdf", "not a directory")),
    # ---------------------------------------------------------------------- CLI arguments: build
    ("cli-build-image-size-0", "build --raw {c}/raw_good --data-dir {out} --image-size 0", ("--image-size", "found 0")),
    ("cli-build-workers-0", "build --raw {c}/raw_good --data-dir {out} --workers 0", ("--workers", "found 0")),
    ("cli-build-unknown-config", "build --raw {c}/raw_good --data-dir {out} --configs all,pandaa", ("--configs", "'pandaa'", "did you mean 'panda'")),
    ("cli-build-raw-missing", "build --raw {c}/no_such_raw --data-dir {out}", ("--raw", "no_such_raw", "not found")),
    ("cli-build-data-dir-is-a-file", "build --raw {c}/raw_good --data-dir {c}/root_sdf.urdf/tfds", ("--data-dir", "root_sdf.urdf", "not a directory")),
    ("cli-build-bad-policy", "build --raw {c}/raw_good --data-dir {out} --on-bad-recording skip", ("--on-bad-recording", "invalid choice: 'skip'")),
    # ------------------------------------------------------------- CLI arguments: diagnose, robots
    ("cli-diagnose-steps-0", "diagnose --steps 0 --out {out}", ("--steps", "found 0")),
    ("cli-diagnose-eval-rollouts-negative", "diagnose --eval-rollouts -1 --out {out}", ("--eval-rollouts", "found -1")),
    ("cli-diagnose-unknown-robot", "diagnose --robots panda,pandaa --out {out}", ("'pandaa'", "did you mean 'panda'")),
    ("cli-diagnose-episodes-0", "diagnose --episodes-per-robot 0 --out {out}", ("--episodes-per-robot", "found 0")),
    ("cli-diagnose-obs-noise", "diagnose --obs-noise 1.5 --out {out}", ("--obs-noise", "found 1.5")),
    ("cli-diagnose-missing-data-dir", "diagnose --data-dir {out}/nowhere --out {out}", ("--data-dir", "nowhere", "not a directory")),
    ("cli-diagnose-target-episodes-0", "diagnose --target-episodes 0 --out {out}", ("--target-episodes", "found 0")),
    ("cli-diagnose-target-over-episodes", "diagnose --target-episodes 5 --episodes-per-robot 3 --out {out}", ("--target-episodes", "--episodes-per-robot (3)", "found 5")),
    ("cli-diagnose-workers-0", "diagnose --workers 0 --out {out}", ("--workers", "found 0")),
    ("cli-diagnose-budget-bogus", "diagnose --budget bogus --out {out}", ("--budget", "invalid choice: 'bogus'")),
    ("cli-robots-check-samples-0", "robots check panda --samples 0", ("--samples", "found 0")),
    ("cli-robots-show-unknown", "robots show pandaa", ("'pandaa'", "did you mean 'panda'")),
    ("cli-robots-calibrate-tolerance", "robots calibrate panda --tolerance -5", ("--tolerance", "found -5")),
    ("cli-register-control-hz-0", f"{GOOD} --ee-link tool --control-hz 0", ("--control-hz", "found 0")),
    ("cli-register-name-taken", "robots register toy_a --gripper-width 0 0.08 --urdf {bad}/good_arm.urdf --ee-link tool", ("user.json", "name: 'toy_a'", "already registered")),
    ("cli-register-registry-dir-missing", f"{GOOD} --ee-link tool --registry {{c}}/nodir/reg.json", ("--registry", "nodir", "does not exist")),
]  # fmt: skip

CASE_IDS = [c[0] for c in CASES]
BY_ID = {c[0]: c for c in CASES}
SUBPROCESS_CASES = ("urdf-malformed-xml", "rec-build-nan-joints", "cli-collect-seed-negative")


# --------------------------------------------------------------------------------- the corpus
def _rewrite(group: h5py.Group, name: str, data: np.ndarray) -> None:
    del group[name]
    group[name] = data


def _cut_steps(path: Path, episode: str, steps: int) -> None:
    """Keep the first ``steps`` rows of every per-step array of ``episode``."""
    with h5py.File(path, "r+") as f:
        group = f[episode]
        T = group["joint_positions"].shape[0]
        names: list[str] = []
        group.visititems(
            lambda n, obj: (
                names.append(n)
                if isinstance(obj, h5py.Dataset) and obj.ndim and obj.shape[0] == T
                else None
            )
        )
        for n in names:
            _rewrite(group, n, group[n][()][:steps])


def _make_recordings(corpus: Path) -> None:
    from xembody.rlds.synthetic import write_synthetic_recordings

    panda = load_registry()["panda"]
    good = corpus / "raw_good"
    write_synthetic_recordings(good, [panda], sessions=1, episodes=2, steps=6, image_size=8)

    def variant(name: str) -> Path:
        shutil.copytree(good, corpus / name)
        return corpus / name / SESSION

    path = variant("raw_truncated")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    variant("raw_not_hdf5").write_text("this is not an HDF5 file\n")
    with h5py.File(variant("raw_nan"), "r+") as f:
        f["episode_1/joint_positions"][3, 0] = np.nan
    with h5py.File(variant("raw_shape"), "r+") as f:
        _rewrite(f["episode_1"], "joint_velocities", np.zeros((6, 3)))
    with h5py.File(variant("raw_missing_key"), "r+") as f:
        del f["episode_1/reward"]
    with h5py.File(variant("raw_missing_attr"), "r+") as f:
        del f["episode_1"].attrs["control_hz"]
    with h5py.File(variant("raw_joint_limits"), "r+") as f:
        f["episode_1/joint_positions"][2, 1] = panda.joint_limits[1][1] + 0.5
    _cut_steps(variant("raw_zero_steps"), "episode_1", 0)
    _cut_steps(variant("raw_one_step"), "episode_1", 1)
    (corpus / "raw_none").mkdir()


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Generated bad inputs beside a good user registry holding :data:`USER_ROBOTS`."""
    c = tmp_path_factory.mktemp("corpus")
    shutil.copy(GOOD_URDF, c / "good_arm.urdf")
    for name in USER_ROBOTS:
        register_robot(
            name, urdf=c / "good_arm.urdf", ee_link="tool", gripper_width=(0, 0.08),
            registry=c / "user.json",
        )  # fmt: skip
    (c / "root_sdf.urdf").write_text("<?xml version='1.0'?>\n<sdf version='1.6'/>\n")
    (c / "registry_empty.json").write_text("")
    (c / "registry_list.json").write_text("[]\n")
    (c / "registry_not_utf8.json").write_bytes(b'{"schema": 1, "embodiments": {"\xff": {}}}')
    valid = (BAD / "registry_valid.json").read_text()
    clash = valid.replace('"toy6"', '"panda"').replace('"good_arm.urdf"', f'"{GOOD_URDF}"')
    (c / "registry_builtin_clash.json").write_text(clash)
    _make_recordings(c)
    return c


@pytest.fixture
def env(corpus: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """The placeholders; $XEMBODY_REGISTRY = the corpus registry, cwd and TFDS data dir in tmp."""
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv(registry_module.REGISTRY_ENV, str(corpus / "user.json"))
    monkeypatch.setenv("TFDS_DATA_DIR", str(tmp_path / "tfds"))
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))
    return {"bad": str(BAD), "c": str(corpus), "out": str(tmp_path / "out"), "tmp": str(tmp_path)}


def _argv(case_id: str, env: dict[str, str]) -> list[str]:
    return shlex.split(BY_ID[case_id][1].format(**env))


def snapshot(*roots: Path) -> dict[str, str]:
    """``{path: sha256 | "dir"}`` of every file and directory under ``roots`` (roots included)."""
    out: dict[str, str] = {}
    for root in roots:
        if not root.exists():
            continue
        if root.is_file():
            out[str(root)] = hashlib.sha256(root.read_bytes()).hexdigest()
            continue
        out[str(root)] = "dir"
        for p in sorted(root.rglob("*")):
            out[str(p)] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _watched(env: dict[str, str]) -> tuple[Path, ...]:
    """The registry, the inputs, the working/output/data dirs (tmp), the built-in registry."""
    return (Path(env["c"]), BAD, Path(env["tmp"]), registry_module.BUILTIN_REGISTRY.resolve())


def check_error(code: object, out: str, err: str, expected: tuple[str, ...]) -> str:
    """Assert the error contract for one case; return the ``error:`` line."""
    assert code == 2, (code, out, err)
    assert "Traceback" not in out + err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines, "nothing on stderr"
    last = lines[-1]
    assert last.startswith("error: "), err
    assert [line for line in lines if line.startswith("error:")] == [last], err  # one error line
    missing = [s for s in expected if s not in last]
    assert not missing, (missing, last)
    return last


def run_in_process(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[object, str, str]:
    try:
        code: object = main(argv)
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    captured = capsys.readouterr()
    return code, captured.out, captured.err


# ----------------------------------------------------------------------------------- the tests
def test_corpus_size_and_kinds() -> None:
    assert len(CASES) >= 30 and len(set(CASE_IDS)) == len(CASES)
    kinds = {c.split("-")[0] for c in CASE_IDS}
    assert kinds == {"urdf", "registry", "rec", "cli"}


@pytest.mark.parametrize("case_id", CASE_IDS)
def test_bad_input_one_error_line_nothing_written(
    case_id: str, env: dict[str, str], capsys: pytest.CaptureFixture[str]
) -> None:
    argv = _argv(case_id, env)
    before = snapshot(*_watched(env))
    code, out, err = run_in_process(argv, capsys)
    check_error(code, out, err, BY_ID[case_id][2])
    assert snapshot(*_watched(env)) == before
    assert not Path(env["out"]).exists()
    assert sorted(read_registry_file(Path(env["c"]) / "user.json")) == list(USER_ROBOTS)


@pytest.mark.parametrize("case_id", SUBPROCESS_CASES)
def test_real_process_behaves_the_same(
    case_id: str, env: dict[str, str], capsys: pytest.CaptureFixture[str]
) -> None:
    argv = _argv(case_id, env)
    before = snapshot(*_watched(env))
    proc = subprocess.run(
        [sys.executable, "-m", "xembody", *argv],
        capture_output=True,
        text=True,
        env=dict(os.environ),  # the fixture's $XEMBODY_REGISTRY, $TFDS_DATA_DIR
        timeout=120,
    )
    line = check_error(proc.returncode, proc.stdout, proc.stderr, BY_ID[case_id][2])
    assert snapshot(*_watched(env)) == before
    code, out, err = run_in_process(argv, capsys)
    assert check_error(code, out, err, BY_ID[case_id][2]) == line  # the same message in-process


def test_missing_mesh_is_a_warning_and_registration_succeeds(
    env: dict[str, str], capsys: pytest.CaptureFixture[str]
) -> None:
    registry = Path(env["tmp"]) / "user.json"
    shutil.copy(Path(env["c"]) / "user.json", registry)
    argv = [*shlex.split(REG), "--urdf", str(BAD / "missing_mesh.urdf"), "--ee-link", "tool"]
    code, out, err = run_in_process([*argv, "--registry", str(registry)], capsys)
    assert code == 0, err
    assert "error" not in err and "Traceback" not in out + err
    warning = [line for line in out.splitlines() if line.startswith("warning")]
    assert any("1 mesh file(s) not found" in w and "base.stl" in w for w in warning), out
    assert sorted(read_registry_file(registry)) == sorted([*USER_ROBOTS, "toy_new"])


def test_quarantine_policy_still_builds_past_bad_recordings(
    env: dict[str, str], capsys: pytest.CaptureFixture[str]
) -> None:
    """The opt-in policy keeps the previous behaviour: the bad episode is listed, the rest built."""
    import json

    out = Path(env["out"])
    argv = ["build", "--raw", f"{env['c']}/raw_nan", "--data-dir", str(out), "--configs", "panda"]
    code, stdout, err = run_in_process([*argv, "--on-bad-recording", "quarantine", "--no-progress"], capsys)  # fmt: skip
    assert code == 0, err
    assert "1 episode(s) quarantined" in stdout
    report = json.loads((out / "xdemo" / "panda" / XDEMO_VERSION / "quarantine.json").read_text())
    (entry,) = report["episodes"]
    assert entry["episode_id"] == 1 and "field 'joint_positions'" in entry["reasons"][0]
    assert not [p for p in out.iterdir() if p.name.startswith(".xdemo-build-")]
