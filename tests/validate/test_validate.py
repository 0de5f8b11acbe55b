"""``xembody validate`` by fault injection: one thing wrong per dataset, and the validator names it.

Every dataset is built by the real builder (``xembody.rlds.build.build``) from IK-generated
recordings of one shared pick task on the built-in ``panda`` and ``ur5e``
(:mod:`validate_recordings`); a fault is injected by patching one step of the builder (its numeric
conversion, its example assembly, its quarantine check) or the registry it reads, and the
validator only reads the TFDS files, as a consumer would.
"""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from validate_recordings import NAME, TASK, build_all, copy_with_joint_beyond_limit

from xembody.errors import ConfigError, DatasetNotFoundError
from xembody.robots.registry import load_registry
from xembody.validate import Finding, ValidationReport, validate_dataset


def _problems(report: ValidationReport) -> list[Finding]:
    return [f for f in report.findings if f.severity in ("error", "warning")]


def test_unmodified_dataset_passes_every_check(clean: tuple[Path, ValidationReport]) -> None:
    _, report = clean
    assert report.ok, report.table(verbose=False)
    assert report.errors == () and report.warnings == ()
    assert report.episodes == {"panda": 4, "ur5e": 4} and report.steps == {
        "panda": 116,  # 30-step recordings without final/: their first 29 steps are stored
        "ur5e": 116,
    }
    from xembody.validate.run import check_ids

    ran = {f.check for f in report.findings}
    assert ran == set(check_ids())  # every check reported (an "ok" line when it passed)
    fk = report.select("physics.fk", "panda")[0]
    assert fk.value["max_pos_err_m"] < 1e-6
    gap = report.select("cross.gripper_gap", "all")[0]
    # opening o means a gap of o x 0.08 m on every gripper (normalize.gripper, one physical scale)
    assert gap.value["gaps_m"]["panda"] == pytest.approx(0.5 * 0.08)
    table = report.table()
    assert table.splitlines()[0].split(" | ") == [
        "check".ljust(20),
        "embodiment",
        "status",
        "detail",
    ]
    assert "0 error(s), 0 warning(s)" in table and table.rstrip().endswith("OK")
    doc = json.loads(report.to_json())
    assert doc["ok"] is True and doc["counts"]["error"] == 0
    assert {tuple(sorted(f)) for f in doc["findings"]} == {
        ("check", "embodiment", "message", "severity", "value")
    }


# ------------------------------------------------------------------ fault injection machinery
def _corrupt_numeric(robot: str, fn: Callable[[np.ndarray, np.ndarray], None]) -> Any:
    """A patched ``plan.convert_numeric`` that edits ``(state, action)`` of ``robot``'s episodes."""
    from xembody.rlds import plan
    from xembody.rlds.convert import ConvertedEpisode

    original = plan.convert_numeric

    def patched(config: Any, episode: Any, rotation: str = "rpy") -> ConvertedEpisode:
        out = original(config, episode, rotation)
        if config.name != robot:
            return out
        state, action = out.state.copy(), out.action.copy()
        fn(state, action)
        return dataclasses.replace(out, state=state, action=action)

    return patched


def _corrupt_example(key: str, fn: Callable[[list[dict[str, Any]]], None]) -> Any:
    """A patched ``convert.episode_example`` that edits the steps of the episode ``key``."""
    from xembody.rlds import convert

    original = convert.episode_example

    def patched(config: Any, episode: Any, numeric: Any, **kwargs: Any) -> dict[str, Any]:
        example = original(config, episode, numeric, **kwargs)
        if episode.meta.key == key:
            fn(example["steps"])
        return example

    return patched


@contextmanager
def _patched(target: str, value: Any) -> Iterator[None]:
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(target, value)
        yield


def _flip_dy(state: np.ndarray, action: np.ndarray) -> None:
    action[:, 1] *= -1


def _wxyz(state: np.ndarray, action: np.ndarray) -> None:
    state[:, 3:7] = state[:, [6, 3, 4, 5]]


def _invert_gripper(state: np.ndarray, action: np.ndarray) -> None:
    action[:, 6] = 1.0 - action[:, 6]


def _double_translation(state: np.ndarray, action: np.ndarray) -> None:
    action[:, :3] = np.clip(2.0 * action[:, :3], -1.0, 1.0)


def _drop_is_last(steps: list[dict[str, Any]]) -> None:
    steps[-1]["is_last"] = False


def _nan_action(steps: list[dict[str, Any]]) -> None:
    steps[7]["action"] = steps[7]["action"].copy()
    steps[7]["action"][2] = np.nan


def _raw_action_padding(steps: list[dict[str, Any]]) -> None:
    steps[4]["raw_action"] = steps[4]["raw_action"].copy()
    steps[4]["raw_action"][-1] = 0.5  # the last of RAW_ACTION_DIM columns: padding


VICTIM_EPISODE = f"panda/{TASK}/session_0/episode_0"

FAULTS: dict[str, tuple[str, Any]] = {
    "dy_flipped": ("xembody.rlds.plan.convert_numeric", _corrupt_numeric("ur5e", _flip_dy)),
    "quaternion_wxyz": ("xembody.rlds.plan.convert_numeric", _corrupt_numeric("panda", _wxyz)),
    "gripper_inverted": (
        "xembody.rlds.plan.convert_numeric",
        _corrupt_numeric("panda", _invert_gripper),
    ),
    "translation_2x": (
        "xembody.rlds.plan.convert_numeric",
        _corrupt_numeric("ur5e", _double_translation),
    ),
    "missing_is_last": (
        "xembody.rlds.convert.episode_example",
        _corrupt_example(VICTIM_EPISODE, _drop_is_last),
    ),
    "nan_action": (
        "xembody.rlds.convert.episode_example",
        _corrupt_example(f"ur5e/{TASK}/session_1/episode_0", _nan_action),
    ),
    "raw_action_padding": (
        "xembody.rlds.convert.episode_example",
        _corrupt_example(VICTIM_EPISODE, _raw_action_padding),
    ),
}


def _errors(report: ValidationReport) -> dict[tuple[str, str], str]:
    return {(f.check, f.embodiment): f.message for f in report.errors}


@pytest.fixture(scope="module")
def faulty(raw: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, ValidationReport]:
    """One dataset per fault in :data:`FAULTS`, built and validated."""
    reports = {}
    for name, (target, patch) in FAULTS.items():
        data_dir = tmp_path_factory.mktemp(f"validate_{name}")
        with _patched(target, patch):
            build_all(raw, data_dir)
        reports[name] = validate_dataset(NAME, data_dir)
    return reports


def test_flipped_dy_is_named_as_a_sign_error(faulty: dict[str, ValidationReport]) -> None:
    report = faulty["dy_flipped"]
    errors = _errors(report)
    assert not report.ok
    assert "dy sign flipped (stored = -1.00 x expected)" in errors[("physics.actions", "ur5e")]
    assert "dy sign flipped" in errors[("physics.integration", "ur5e")]
    sign = errors[("cross.action_sign", "ur5e")]
    assert "likely sign error" in sign and "dy (mean -" in sign and "dx" not in sign
    # the physics of the other robot are untouched; with two robots the mirror names both
    assert {e for _, e in errors if _ != "cross.action_sign"} == {"ur5e"}


def test_wxyz_quaternion_is_named(faulty: dict[str, ValidationReport]) -> None:
    errors = _errors(faulty["quaternion_wxyz"])
    assert "stored quaternion is wxyz, expected xyzw" in errors[("physics.fk", "panda")]
    assert ("physics.fk", "ur5e") not in errors


def test_inverted_gripper_is_named(faulty: dict[str, ValidationReport]) -> None:
    errors = _errors(faulty["gripper_inverted"])
    assert set(errors) == {("physics.gripper", "panda")}
    assert "anti-correlates with the finger width" in errors[("physics.gripper", "panda")]
    assert "gripper inverted? (1 must be open)" in errors[("physics.gripper", "panda")]


def test_doubled_translation_is_named(faulty: dict[str, ValidationReport]) -> None:
    report = faulty["translation_2x"]
    errors = _errors(report)
    assert "dx scaled (stored = +2.00 x expected)" in errors[("physics.actions", "ur5e")]
    assert "dz scaled (stored = +2.00 x expected)" in errors[("physics.integration", "ur5e")]
    ranges = report.select("cross.action_range", "ur5e", "warning")
    assert ranges and re.search(r"dx span 0\.\d+ vs 0\.\d+ \((1\.9|2\.0)\dx\)", ranges[0].message)
    assert not report.select("physics", "panda", "error")


def test_missing_is_last_is_named(faulty: dict[str, ValidationReport]) -> None:
    errors = _errors(faulty["missing_is_last"])
    assert set(errors) == {("structure.flags", "panda")}
    assert (
        f"1/4 episode(s) with wrong is_first/is_last: {VICTIM_EPISODE}: no is_last"
        in (errors[("structure.flags", "panda")])
    )


def test_nan_action_is_named(faulty: dict[str, ValidationReport]) -> None:
    errors = _errors(faulty["nan_action"])
    assert errors[("numbers.finite", "ur5e")] == (
        f"action: NaN/Inf on 1 step(s), first at ur5e/{TASK}/session_1/episode_0 step 7"
    )
    assert {e for _, e in errors} == {"ur5e"}


def test_non_zero_padding_is_named(faulty: dict[str, ValidationReport]) -> None:
    from xembody.rlds.features import RAW_ACTION_DIM

    errors = _errors(faulty["raw_action_padding"])
    assert set(errors) == {("structure.metadata", "panda")}
    assert errors[("structure.metadata", "panda")].startswith(
        f"{VICTIM_EPISODE} step 4: raw_action column {RAW_ACTION_DIM - 1} is not zero, beyond the "
        "episode's raw_action_dim = 8 (padding must be zero)"
    )


def test_offset_base_frame_is_named(raw: Path, tmp_path: Path) -> None:
    """ur5e's ``T_canonical_urdfbase`` 0.5 m off: consistent data, wrong place."""
    from xembody.robots import registry as registry_module

    body = json.loads(registry_module.BUILTIN_REGISTRY.read_text())
    T = body["embodiments"]["ur5e"].setdefault("T_canonical_urdfbase", {})
    translation = list(T.get("translation", [0.0, 0.0, 0.0]))
    T["translation"] = [translation[0] + 0.5, *translation[1:]]
    shifted = tmp_path / "registry.json"
    shifted.write_text(json.dumps(body))
    with _patched("xembody.robots.registry.BUILTIN_REGISTRY", shifted):
        report = validate_dataset(NAME, build_all(raw, tmp_path / "data"))
    errors = _errors(report)
    assert set(errors) == {
        ("physics.workspace", "ur5e"),
        ("cross.workspace", "ur5e"),
        ("cross.workspace", "panda"),
    }
    assert (
        "TCP outside the declared workspace on 100% of 116 steps"
        in (errors[("physics.workspace", "ur5e")])
    )
    assert "offset base frame?" in errors[("cross.workspace", "ur5e")]
    assert report.select("cross.workspace", "ur5e")[0].value["distance_m"] == pytest.approx(
        0.5, abs=0.03
    )


def test_joint_beyond_limit_is_named(raw: Path, tmp_path: Path) -> None:
    """A joint 0.1 rad past its limit, consistent FK (the builder's quarantine is bypassed)."""
    from xembody.rlds import plan

    raw2 = copy_with_joint_beyond_limit(raw, tmp_path / "raw")
    original = plan.check_episode

    def lenient(cfg: Any, episode: Any) -> list[str]:
        # the injected step past the limit is also a jump: bypass both quarantine reasons
        return [
            r for r in original(cfg, episode) if not r.startswith(("joint limits", "joint jump"))
        ]

    with _patched("xembody.rlds.plan.check_episode", lenient):
        report = validate_dataset(NAME, build_all(raw2, tmp_path / "data"))
    errors = _errors(report)
    assert set(errors) == {("physics.joint_limits", "panda")}
    assert errors[("physics.joint_limits", "panda")].startswith(
        "1 joint(s) beyond the URDF limits: panda_joint7 = +2.9973 outside [-2.8973, +2.8973] at "
        f"{VICTIM_EPISODE} step 12"
    )
    assert report.select("physics.fk", "panda")[0].severity == "info"  # consistent, only illegal


# ------------------------------------------------------------------------------------ the CLI
def test_cli_table_json_plots_and_exit_status(
    clean: tuple[Path, ValidationReport],
    faulty: dict[str, ValidationReport],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from xembody.cli import main

    data_dir, _ = clean
    args = ["validate", NAME, "--data-dir", str(data_dir)]
    code = main([*args, "--json", str(tmp_path / "r.json"), "--plots", str(tmp_path / "plots")])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "physics.fk           | panda      | ok     | state = FK(joint_state)" in out
    assert json.loads((tmp_path / "r.json").read_text())["ok"] is True
    pngs = sorted(p.name for p in (tmp_path / "plots").iterdir())
    assert pngs == ["actions.png", "states.png", "tcp_trajectories.png"]
    assert all((tmp_path / "plots" / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    nan_dir = Path(faulty["nan_action"].version_dir).parents[2]
    assert main(["validate", NAME, "--data-dir", str(nan_dir), "--problems-only"]) == 1
    out = capsys.readouterr().out
    assert "numbers.finite | ur5e       | ERROR  | action: NaN/Inf on 1 step(s)" in out
    assert "| ok " not in out and out.rstrip().endswith("FAILED")
    assert main(["validate", "xdemo/al", "--data-dir", str(data_dir)]) == 2
    assert "error: xdemo/al: no prepared config" in capsys.readouterr().err


def test_split_and_name_errors(clean: tuple[Path, ValidationReport]) -> None:
    data_dir, _ = clean
    train = validate_dataset(NAME, data_dir, split="train")
    assert train.ok and sum(train.episodes.values()) == 6  # 2 sessions of 8 hashed into val
    with pytest.raises(ConfigError, match=r"split: xdemo/all has no split 'trian' \(did you mean"):
        validate_dataset(NAME, data_dir, split="trian")
    with pytest.raises(DatasetNotFoundError, match=r"dataset name: expected 'xdemo/<config>"):
        validate_dataset("tfds/xdemo/all", data_dir)
    with pytest.raises(DatasetNotFoundError, match=r"data dir .*elsewhere does not exist"):
        validate_dataset(NAME, data_dir / "elsewhere")
    assert validate_dataset("all", data_dir, split="val").dataset == NAME  # bare config name
    with pytest.raises(ConfigError, match=r"Finding.severity: expected one of error, warning"):
        Finding("x", "all", "fatal", "m")  # type: ignore[arg-type]


# ------------------------------------------------------ unit checks on hand-made episodes (no TF)
def _context(
    actions: dict[str, np.ndarray],
    states: dict[str, np.ndarray] | None = None,
    configs: dict[str, Any] | None = None,
    metadata: dict[str, Any] | None = None,
) -> Any:
    from xembody.validate.context import Context
    from xembody.validate.readers.tfds import EpisodeData, LoadedDataset

    episodes = {}
    for robot, action in actions.items():
        T = action.shape[0]
        state = states[robot] if states else np.tile([0.5, 0, 0, 1, 0, 0, 0, 0.04], (T, 1))
        meta = {
            "embodiment": robot,
            "task": "pick",
            "episode_id": f"{robot}/pick/session_0/episode_0",
        }
        none: dict[str, Any] = dict.fromkeys(
            ("joint_state", "joint_state_mask", "reward", "discount", "is_first", "is_last",
             "is_terminal", "timestamp", "language"),
        )  # fmt: skip
        episodes[robot] = (
            EpisodeData(split="train", metadata=meta, state=state.astype(np.float32),
                        action=action.astype(np.float32), **none),
        )  # fmt: skip
    data = LoadedDataset(NAME, "all", Path("."), "all", tuple(e for v in episodes.values() for e in v),
                         {}, {}, metadata or {}, None)  # fmt: skip
    return Context(data=data, configs=configs or {}, episodes=episodes)


def test_sign_check_ignores_dimensions_without_a_clear_sign() -> None:
    """Real Lift data: dy is +-3 mm noise around 0 on both robots; mirrored or not, no sign."""
    from xembody.validate.cross import check_action_sign

    rng = np.random.default_rng(0)
    a, b = np.zeros((60, 7)), np.zeros((60, 7))
    a[:, 1] = rng.normal(-0.002, 0.015, 60) + np.where(np.arange(60) % 7 == 0, -0.03, 0.0)
    b[:, 1] = -a[:, 1]  # an exact mirror, but of noise
    assert all(f.severity == "info" for f in check_action_sign(_context({"r1": a, "r2": b})))
    a[:, 1] = np.abs(rng.normal(0.2, 0.1, 60))  # a clear positive motion ...
    b[:, 1] = -a[:, 1] * rng.uniform(0.9, 1.1, 60)  # ... mirrored
    flagged = [f.embodiment for f in check_action_sign(_context({"r1": a, "r2": b}))
               if f.severity == "error"]  # fmt: skip
    assert flagged == ["r1", "r2"]


def test_quaternion_sign_change_between_steps_is_an_error() -> None:
    from xembody.validate.numeric import check_quaternion

    # a 1.0.0 dataset (no q_ref in its metadata): the qw >= 0 rule
    state = np.tile([0.5, 0, 0, 1.0, 0, 0, 0, 0.04], (6, 1))
    state[3:, 3] = -1.0  # the same rotation (qw = 0), the other sign
    (finding,) = check_quaternion(_context({"r1": np.zeros((6, 7))}, {"r1": state}))
    assert finding.severity == "error"
    assert finding.value == {"sign_rule_broken": 0, "sign_changes": 1}
    assert "changes sign between 1 pair(s) of consecutive steps" in finding.message
    assert "first at r1/pick/session_0/episode_0 step 2" in finding.message
    # 2.0.0 declares the hemisphere rule around q_ref = gripper down
    hemisphere = {"q_ref_xyzw": [1.0, 0.0, 0.0, 0.0]}
    ctx = _context({"r1": np.zeros((6, 7))}, {"r1": state}, metadata=hemisphere)
    (finding,) = check_quaternion(ctx)
    assert finding.severity == "error"
    assert finding.value == {"sign_rule_broken": 3, "sign_changes": 1}
    assert "sign rule q . q_ref >= 0, q_ref = [1.0, 0.0, 0.0, 0.0] broken on 3/6" in finding.message
    # a tilt across qw = 0 near gripper down: continuous under the hemisphere rule
    angle = np.linspace(-0.01, 0.01, 6)  # rad about x, around 180 deg
    tilted = np.tile([0.5, 0, 0, 0, 0, 0, 0, 0.04], (6, 1))
    tilted[:, 3], tilted[:, 6] = np.cos(angle / 2), np.sin(angle / 2)  # qw changes sign
    (finding,) = check_quaternion(
        _context({"r1": np.zeros((6, 7))}, {"r1": tilted}, metadata=hemisphere)
    )
    assert finding.severity == "info" and "no sign change" in finding.message
    state[3:, 6] = -0.2  # qw < 0 under the 1.0.0 rule: an error
    state[3:, 3] = np.sqrt(1 - 0.04)
    (finding,) = check_quaternion(_context({"r1": np.zeros((6, 7))}, {"r1": state}))
    assert (
        finding.severity == "error" and "sign rule qw >= 0 broken on 3/6 step(s)" in finding.message
    )


def test_stale_statistics_are_named(clean: tuple[Path, ValidationReport], tmp_path: Path) -> None:
    data_dir, _ = clean
    copy = tmp_path / "data"
    shutil.copytree(data_dir, copy)
    (path,) = copy.glob("xdemo/all/*/xembody_statistics.json")
    stats = json.loads(path.read_text())
    stats["embodiments"]["ur5e"]["num_trajectories"] += 1
    stats["embodiments"]["ur5e"]["action"]["mean"][1] += 0.01
    path.write_text(json.dumps(stats))
    errors = _errors(validate_dataset(NAME, copy))
    assert set(errors) == {("structure.statistics", "ur5e")}
    assert errors[("structure.statistics", "ur5e")] == (
        "xembody_statistics.json is stale: num_trajectories 3, train has 2; action mean differs "
        "from the train split"
    )
    # the consumers' file: a stale number, then xembody's old meaning of mask
    (consumer,) = copy.glob("xdemo/all/*/dataset_statistics.json")
    original = consumer.read_text()
    stats = json.loads(original)
    stats["proprio"]["std"][2] += 0.01
    consumer.write_text(json.dumps(stats))
    errors = _errors(validate_dataset(NAME, copy))
    assert errors[("structure.oxe_stats", "all")] == (
        "dataset_statistics.json: proprio std differs from the train split"
    )
    stats = json.loads(original)
    stats["action"]["mask"] = [True] * 7  # "commanded", not "normalize"
    stats["embodiments"] = {}
    consumer.write_text(json.dumps(stats))
    message = _errors(validate_dataset(NAME, copy))[("structure.oxe_stats", "all")]
    assert (
        "top-level keys" in message
        and "action.mask: expected [True, True, True, True, True, True, False]" in message
    )


def test_cross_checks_leave_out_dimensions_a_robot_does_not_command() -> None:
    """fetch commands no rotation (registry action_mask): its droll is not compared."""
    from xembody.validate.cross import check_action_sign

    registry = load_registry()
    rng = np.random.default_rng(1)
    a, b = np.zeros((60, 7)), np.zeros((60, 7))
    a[:, 1] = a[:, 3] = np.abs(rng.normal(0.2, 0.1, 60))
    b[:, 1], b[:, 3] = a[:, 1], -a[:, 3]  # droll mirrored, dy the same
    configs = {"panda": registry["panda"], "fetch": registry["fetch"]}
    assert not registry["fetch"].action_mask[3]
    findings = check_action_sign(_context({"panda": a, "fetch": b}, configs=configs))
    assert [f.severity for f in findings] == ["info", "info"]
    assert all("droll" not in f.value for f in findings)
    configs["fetch"] = registry["ur5e"]  # a robot that does command rotation: now flagged
    findings = check_action_sign(_context({"panda": a, "fetch": b}, configs=configs))
    assert [f.severity for f in findings] == ["error", "error"] and "droll" in findings[0].message


def test_import_is_light() -> None:
    import subprocess
    import sys

    code = (
        "import sys, xembody.validate, xembody.validate.report, xembody.cli.validate; "
        "print([m for m in ('tensorflow', 'torch', 'mujoco', 'robosuite', 'matplotlib') "
        "if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_a_urdf_simulated_arm_shares_the_robosuite_scene() -> None:
    """cross.workspace compares grasp positions within one scene layout: a ``mujoco_urdf`` arm is
    mounted in robosuite's task scene, so it is compared with the robosuite arms."""
    import dataclasses

    from xembody.validate.context import Context
    from xembody.validate.cross import _scene

    panda = load_registry()["panda"]
    assert panda.simulator is not None
    urdf = dataclasses.replace(
        panda,
        simulator=dataclasses.replace(
            panda.simulator, backend="mujoco_urdf", robot="Mine", init_qpos=(0.0,) * 7
        ),
    )
    ctx = Context(data=None, configs={"panda": panda, "mine": urdf}, episodes={})  # type: ignore[arg-type]
    assert _scene(ctx, "mine") == _scene(ctx, "panda") == "robosuite"
    assert _scene(ctx, "unknown") == "?"
