"""The task table (xembody/tasks.py) is the one declaration every layer reads: each entry is
complete and consistent, and the environments, the experts, the reach check, the diagnostic and
ingest take their task facts from it."""

from __future__ import annotations

import pytest

from xembody.envs.experts import EXPERT_CLASSES, EXPERTS, make_expert
from xembody.envs.fetch import FETCH_TASKS, fetch_env_id
from xembody.envs.reach import reach_region
from xembody.envs.registration import env_ids
from xembody.errors import ConfigError
from xembody.tasks import TASKS, TaskSpec, get_task, robosuite_tasks


@pytest.mark.parametrize("name", list(TASKS))
def test_every_task_is_one_complete_declaration(name: str) -> None:
    spec = TASKS[name]
    assert spec.name == name
    assert spec.robosuite_env is not None or spec.fetch_scene is not None, "a task needs a scene"
    assert spec.instruction and spec.success and spec.horizon > 0
    assert spec.object_state_dim == 7 * len(spec.objects) > 0
    assert spec.diagnose_chunk >= 1
    assert spec.expert is None or spec.expert in EXPERT_CLASSES, spec.expert
    if spec.reach_region is not None:
        assert len(spec.reach_region) == 3
        assert all(lo < hi for lo, hi in spec.reach_region)
    start = spec.start_pose()
    assert start.shape == (4, 4) and tuple(start[:3, 3]) == spec.start_position


def test_every_layer_reads_the_table() -> None:
    from xembody.diagnose.experiment import default_chunk
    from xembody.interchange.ingest import default_instruction

    robosuite = robosuite_tasks()
    for name, spec in TASKS.items():
        assert (name in robosuite) == (spec.robosuite_env is not None)
        assert (name in FETCH_TASKS) == (spec.fetch_scene is not None)
        assert (f"xembody/{name}-Panda-v0" in env_ids()) == (name in robosuite)
        assert (name in EXPERTS) == (spec.expert is not None)
        assert reach_region(name) == spec.reach_region
        assert default_chunk(name) == spec.diagnose_chunk
        assert default_instruction(name.lower()) == spec.instruction
    assert default_chunk("wipe") == 1  # a task outside the table (ingested)
    assert fetch_env_id("Reach") == "xembody/Reach-Fetch-v0"
    assert type(make_expert("LiftLow", seed=0)).__name__ == get_task("LiftLow").expert
    assert make_expert("LiftLow", seed=0).spec.hover == get_task("LiftLow").hover


def test_a_fetch_only_task_is_refused_on_a_robosuite_arm() -> None:
    from xembody.envs.env import XEmbodyEnv

    assert isinstance(TASKS["Reach"], TaskSpec) and TASKS["Reach"].robosuite_env is None
    with pytest.raises(ConfigError, match=r"task 'Reach': no robosuite scene \(it runs on Fetch"):
        XEmbodyEnv("Reach", "panda")
    with pytest.raises(ConfigError, match=r"task 'Reach': no scripted expert"):
        make_expert("Reach")
