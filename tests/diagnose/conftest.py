"""The diagnostic's tests share one tiny synthetic xdemo build."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from xembody.robots import load_registry


@pytest.fixture(scope="session")
def data_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """8 sessions of 4 synthetic episodes per robot (even episode ids succeed; 20 steps, closing
    at 10), with one 7-number object pose per step as Lift's environment observes it."""
    from dataclasses import replace

    from xembody.collect.recording import RecordingWriter, recording_path
    from xembody.rlds.build import build
    from xembody.rlds.synthetic import synthetic_episode

    root = tmp_path_factory.mktemp("exp_data")
    reg = load_registry()
    for robot in ("panda", "ur5e"):
        for session in range(8):
            path = recording_path(root / "raw", robot, "Lift", session)
            with RecordingWriter(path, robot=robot, task="Lift", session=session) as writer:
                for k in range(4):
                    ep = synthetic_episode(reg[robot], session=session, episode_id=k, steps=20,
                                           image_size=None, success=k % 2 == 0,
                                           task="Lift")  # fmt: skip
                    pose = np.zeros((21, 7))  # the 20 steps' and the final one
                    pose[:20, :3], pose[:, 6] = ep.object_state[:, :3], 1.0
                    pose[20, :3] = ep.final_object_state[:3]
                    # rolled out in the default (canonical-start) envs: recorded as such
                    meta = replace(ep.meta, start="canonical")
                    writer.append(replace(ep, object_state=pose[:20], final_object_state=pose[20],
                                          meta=meta))  # fmt: skip
    build(root / "raw", data_dir=root / "tfds", configs=["all", "panda", "ur5e"], image_size=8,
          progress=False)  # fmt: skip
    return root / "tfds"
