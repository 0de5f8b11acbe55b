"""A killed ``xembody robots register`` never leaves a partial registry.

The real command is SIGKILLed at many points of its run (0 to its measured normal duration); after
each kill the registry parses and is either byte-identical to the old one or the complete new one
(old entries unchanged plus the new robot). The only thing a kill may leave is a uniquely named
temporary file, which the next registration removes. Deterministic variants fail or kill the
writer exactly before and after the atomic ``os.replace``.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import _child
import pytest

from xembody import _atomic
from xembody.cli import main
from xembody.robots.register import register_robot
from xembody.robots.registry import read_registry_file

GOOD = Path(__file__).parent / "bad_inputs" / "good_arm.urdf"
OLD_ROBOTS = ("toy_a", "toy_b", "toy_c")
#: Kill points: fractions of the measured normal duration of one registration, and offsets (s)
#: around the measured moment the registry file changed.
KILL_FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)
NEAR_WRITE = (-0.08, -0.04, -0.02, 0.0, 0.02, 0.04, 0.08, 0.12)
TEMP_NAME = re.compile(r"\.user\.json\.\d+\.[0-9a-f]{8}\.tmp")


def _seeded(directory: Path) -> Path:
    directory.mkdir()
    reg = directory / "user.json"
    for name in OLD_ROBOTS:
        register_robot(name, urdf=GOOD, ee_link="tool", gripper_width=(0, 0.08), registry=reg)
    return reg


def _command(reg: Path, name: str) -> list[str]:
    return [
        sys.executable, "-m", "xembody", "robots", "register", name, "--urdf", str(GOOD),
        "--ee-link", "tool", "--gripper-width", "0", "0.08", "--registry", str(reg),
    ]  # fmt: skip


def _measure(reg: Path) -> tuple[float, float]:
    """(duration of one normal registration, seconds until the registry file changed), in s."""
    before = reg.read_bytes()
    start = time.perf_counter()
    proc = subprocess.Popen(
        _command(reg, "arm_probe"), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    t_write = None
    while proc.poll() is None:
        if t_write is None and reg.read_bytes() != before:
            t_write = time.perf_counter() - start
        time.sleep(0.002)
    duration = time.perf_counter() - start
    assert proc.returncode == 0 and "arm_probe" in read_registry_file(reg)
    return duration, duration if t_write is None else t_write


def _others(reg: Path) -> list[str]:
    """Files beside the registry other than the registry and its lock file."""
    return sorted(
        p.name for p in reg.parent.iterdir() if p.name not in {reg.name, "user.json.lock"}
    )


def test_sigkill_at_any_point_leaves_old_or_complete_new_registry(tmp_path: Path) -> None:
    reg = _seeded(tmp_path / "reg")
    duration, t_write = _measure(_seeded(tmp_path / "probe"))
    delays = sorted(
        [f * duration for f in KILL_FRACTIONS] + [max(0.0, t_write + d) for d in NEAR_WRITE]
    )

    old_bytes, old = reg.read_bytes(), read_registry_file(reg)
    outcomes: list[str] = []
    for k, delay in enumerate(delays):
        name = f"arm_{k}"
        proc = subprocess.Popen(
            _command(reg, name), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)  # a no-op if it already finished
        proc.wait(timeout=60)
        now_bytes = reg.read_bytes()
        now = read_registry_file(reg)  # parses and validates, whatever the kill point
        if now_bytes == old_bytes:
            outcomes.append("old")
        else:
            assert sorted(now) == sorted([*old, name]), (delay, sorted(now))
            assert all(now[n] == old[n] for n in old)
            outcomes.append("new")
            old_bytes, old = now_bytes, now
        assert all(TEMP_NAME.fullmatch(n) for n in _others(reg)), _others(reg)
    assert outcomes[0] == "old", outcomes  # killed at once: nothing written

    # the next registration succeeds and clears what the killed ones left
    result = subprocess.run(_command(reg, "arm_next"), capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert sorted(read_registry_file(reg)) == sorted([*old, "arm_next"])
    assert _others(reg) == [], outcomes


def test_failed_replace_leaves_the_registry_byte_identical(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    reg = _seeded(tmp_path / "reg")
    before = reg.read_bytes()
    real_replace = os.replace

    def failing(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        if Path(dst) == reg:
            raise OSError(28, "No space left on device")
        real_replace(src, dst)

    monkeypatch.setattr(_atomic.os, "replace", failing)
    code = main(_command(reg, "arm_x")[3:])
    err = capsys.readouterr().err
    assert code == 2
    assert err == f"error: {reg}: write failed (No space left on device)\n"
    assert reg.read_bytes() == before
    assert _others(reg) == []  # the temporary file is removed on failure


@pytest.mark.parametrize("where", ["before", "after"])
def test_kill_just_before_or_after_the_replace(tmp_path: Path, where: str) -> None:
    reg = _seeded(tmp_path / "reg")
    before = reg.read_bytes()
    child = _child.start("kill", str(reg), str(GOOD), where)  # SIGKILLs itself at ``where``
    child.communicate(timeout=120)
    assert child.returncode == -signal.SIGKILL
    if where == "before":
        assert reg.read_bytes() == before
        (tmp,) = _others(reg)  # the complete new text, never moved into place
        assert TEMP_NAME.fullmatch(tmp)
        assert "arm_x" in (reg.parent / tmp).read_text()
    else:
        assert sorted(read_registry_file(reg)) == sorted([*OLD_ROBOTS, "arm_x"])
        assert _others(reg) == []
    register_robot("arm_y", urdf=GOOD, ee_link="tool", gripper_width=(0, 0.08), registry=reg)
    expected = [*OLD_ROBOTS, "arm_y"] + (["arm_x"] if where == "after" else [])
    assert sorted(read_registry_file(reg)) == sorted(expected)
    assert _others(reg) == []  # the killed writer's temporary file is gone
