"""The rollouts place the arm as the training data was recorded (episode_metadata/start), in the
task the data is of."""

from __future__ import annotations

import numpy as np
import pytest

from xembody.diagnose.data import EpisodeArrays
from xembody.diagnose.experiment import check_start_mode, check_task
from xembody.errors import DatasetError


def _episode(start: str | None, task: str = "Lift") -> EpisodeArrays:
    z = np.zeros((3, 8))
    return EpisodeArrays("panda", f"panda/{task}/session_0/episode_0", True, z, z[:, :7], z[:, :7],
                         np.ones(7, bool), start=start)  # fmt: skip


def test_start_mode_must_match_the_data() -> None:
    check_start_mode("canonical", {"panda": [_episode("canonical")]})
    check_start_mode("native", {"panda": [_episode(None)]})  # datasets before 2.0.0: no field
    with pytest.raises(DatasetError, match=r"xdemo/panda: episode_metadata/start is \['native'\]"
                       r".*pass --start native"):  # fmt: skip
        check_start_mode("canonical", {"panda": [_episode("native")]})
    with pytest.raises(DatasetError, match=r"\['canonical', 'native'\]"):
        check_start_mode("canonical", {"panda": [_episode("native"), _episode("canonical")]})


def test_training_data_must_be_of_the_rollouts_task() -> None:
    check_task("LiftNear", {"panda": [_episode("canonical", "LiftNear")]})
    with pytest.raises(DatasetError, match=r"xdemo/panda: the episodes are of task \['Lift'\], "
                       r"the rollouts would run 'LiftNear'; pass --task Lift"):  # fmt: skip
        check_task("LiftNear", {"panda": [_episode("canonical")]})
    with pytest.raises(DatasetError, match=r"\['Lift', 'LiftNear'\]"):
        check_task("Lift", {"panda": [_episode("canonical"), _episode("canonical", "LiftNear")]})
