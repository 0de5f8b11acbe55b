"""``xembody robots expert``: the scripted experts' success table (xembody/envs/expert_success.py)."""

from __future__ import annotations

import pytest

from xembody.envs.expert_success import Perturbation


def test_robots_expert_prints_one_row_per_robot_and_one_column_per_task(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from xembody.cli import main

    argv = ["robots", "expert", "--task", "Lift", "--robots", "panda", "--seeds", "1",
            "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "expert success over 1 seeds (failure_fraction=0, the expert's own grasp)"
    assert out[1].split() == ["robot", "Lift"]
    assert out[2].split() == ["panda", "100.0%"]  # the Panda's expert lifts the cube of seed 0


def test_a_perturbation_changes_the_expert_it_names() -> None:
    from xembody.envs.experts import make_expert

    expert = make_expert("Lift", seed=0)
    kind = type(expert)
    same = Perturbation().apply(make_expert("Lift", seed=0))
    assert type(same) is kind and str(Perturbation()) == "the expert's own grasp"
    changed = Perturbation(lift_after=3, lift_speed=0.2, settled_mm=1.0, yaw_offset_deg=10.0)
    changed.apply(expert)
    assert (expert.min_close_steps, expert.max_close_steps) == (3, 3)
    assert (expert.lift_speed, expert.settled_m) == (0.2, 0.001)
    assert isinstance(expert, kind) and type(expert) is not kind  # the grasp rotation offset
    assert str(changed) == "lift_after=3, lift_speed=0.2, settled_mm=1, yaw_offset_deg=10"


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--seeds", "0"], ("--seeds", "found 0")),
        (["--workers", "0"], ("--workers", "found 0")),
        (["--failure-fraction", "1.5"], ("--failure-fraction", "found 1.5")),
        (["--task", "Reach"], ("--task", "'Reach' has no scripted expert")),
        (["--task", "Lfit"], ("'Lfit'", "did you mean 'Lift'")),
        (["--robots", "pandaa"], ("'pandaa'", "did you mean 'panda'")),
    ],
)
def test_bad_arguments_are_one_line(
    argv: list[str], words: tuple[str, ...], capsys: pytest.CaptureFixture[str]
) -> None:
    from xembody.cli import main

    assert main(["robots", "expert", *argv]) != 0
    err = capsys.readouterr().err
    for word in words:
        assert word in err, err
