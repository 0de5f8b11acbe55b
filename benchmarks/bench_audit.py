"""``xembody audit`` on 200 episodes against just reading the same episodes.

The data: 200 episodes of 100 steps of smooth random panda joint motion (URDF forward
kinematics), written as recordings (plain HDF5: the 8-D state with the gripper width, a 7-D
end-effector delta action in foreign conventions, the joints, the gripper joints, timestamps).

- xembody: ``audit(source, robot="panda")``, everything included (opening the source, reading
  every episode, the hypothesis search, forward kinematics of the joints and the frame fit,
  the gripper, re-scoring);
- baseline: reading the same episodes with the audit's reader (``open_source(...).read()``).

Times in seconds (lower is better); the ratio is how many readings one audit costs. The issue's
bound is 30 s for 200 episodes on 2 cores.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._table import BenchRow

EPISODES, STEPS = 200, 100


def _write(path: Path) -> Path:
    import h5py

    from benchmarks.bench_normalize import panda
    from xembody.normalize.conventions import (
        ActionConventions,
        CommonEpisode,
        Conventions,
        GripperEncoding,
        to_foreign,
    )
    from xembody.normalize.state import gripper_widths, tcp_poses

    config = panda()
    rng = np.random.default_rng(0)
    lim = np.array(config.joint_limits)
    mid, half = lim.mean(axis=1), (lim[:, 1] - lim[:, 0]) / 2
    conventions = Conventions(
        action=ActionConventions(
            frame="tool", translation_unit="cm", rotation="euler_zyx_intrinsic",
            gripper=GripperEncoding(6, (-1.0, 1.0), "closed_high"),
        )
    )  # fmt: skip
    t = np.arange(STEPS)
    target = path / "episodes.h5"
    with h5py.File(target, "w") as f:
        for e in range(EPISODES):
            phase = rng.uniform(0, 2 * np.pi, config.dof)
            q = mid + 0.3 * half * np.sin(2 * np.pi * t[:, None] / 60.0 + phase)
            command = np.where((t // 25) % 2 == 0, 1.0, 0.0)
            finger = np.clip(np.convolve(command, np.ones(8) / 8)[:STEPS], 0, 1) * 0.04
            grip = np.repeat(finger[:, None], len(config.gripper.joint_names), axis=1)
            poses = tcp_poses(config, q)
            width = gripper_widths(config, grip, (STEPS,))
            foreign = to_foreign(conventions, CommonEpisode(poses, width, command, q))
            group = f.create_group(f"episode_{e}")
            for key, value in (("state", foreign.state), ("actions", foreign.action),
                               ("joint_positions", q), ("gripper_qpos", grip),
                               ("timestamps", t / 20.0)):  # fmt: skip
                group.create_dataset(key, data=np.asarray(value, np.float32))
    return target


def run() -> list[BenchRow]:
    from xembody.interchange.audit import audit
    from xembody.interchange.audit.sources import open_source

    with tempfile.TemporaryDirectory() as tmp:
        source = _write(Path(tmp))
        best_read = best_audit = float("inf")
        for _ in range(2):
            start = time.perf_counter()
            episodes = list(open_source(source).read())
            best_read = min(best_read, time.perf_counter() - start)
            assert len(episodes) == EPISODES
            start = time.perf_counter()
            result = audit(source, robot="panda")
            best_audit = min(best_audit, time.perf_counter() - start)
        wrong = [f.field for f in result.findings if f.field == "action.rotation"
                 and f.value != "euler_zyx_intrinsic"]  # fmt: skip
        assert not wrong, wrong
    figure = f"audit {EPISODES} episodes x {STEPS} steps (panda FK)"
    return [BenchRow(figure, best_audit, best_read, "reading them", "s")]
