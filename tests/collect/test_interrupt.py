"""A killed ``xembody collect`` loses at most the episodes in flight: re-running it yields exactly
the requested episodes, none duplicated, and no file is ever left half-written."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from xembody.collect.recording import list_recordings, read_header, read_recording

EPISODES, SESSIONS = 6, 2


def _command(out: Path) -> list[str]:
    return [
        sys.executable, "-m", "xembody", "collect", "--task", "Lift", "--robots", "panda",
        "--episodes", str(EPISODES), "--sessions", str(SESSIONS), "--workers", "1",
        "--raw", str(out), "--image-size", "0", "--failure-fraction", "0", "--seed", "5",
    ]  # fmt: skip


def _finished(out: Path) -> int:
    try:
        return len(json.loads((out / "manifest.json").read_text())["episodes"])
    except (FileNotFoundError, json.JSONDecodeError, KeyError):
        return 0


def test_kill_then_rerun_gives_exactly_the_requested_episodes(tmp_path: Path) -> None:
    out = tmp_path / "raw"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.Popen(
        _command(out), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 240
    while _finished(out) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    assert proc.poll() is None, "collect finished before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_at = _finished(out)
    assert 2 <= killed_at < EPISODES

    rerun = subprocess.run(_command(out), env=env, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert f"skipped {killed_at} already finished" in rerun.stdout

    files = list_recordings(out)
    assert len(files) == SESSIONS
    ids = [read_header(f).episode_ids for f in files]
    assert ids == [(0, 1, 2), (0, 1, 2)]  # every requested episode once, none duplicated
    assert sum(len(list(read_recording(f, images=False))) for f in files) == EPISODES
    assert _finished(out) == EPISODES
    assert not list(out.rglob("*.tmp")), "a temporary file was left behind"
