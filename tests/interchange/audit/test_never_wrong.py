"""The audit is never confidently wrong: data built so that a convention cannot be told.

Each case writes small kinematic panda episodes (no simulator) whose data leaves some convention
open or ambiguous (rotations about one axis, a gripper that never moves, two column blocks that
both move like a position, per-episode mixed conventions, heavy noise, a permuted state, joints
in the state) and audits them in memory. Every determined finding must be the truth; the ones the
data cannot tell must be undetermined, with a reason.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from xembody.interchange.audit.data import AuditData, AuditEpisode
from xembody.interchange.audit.findings import Finding
from xembody.interchange.audit.infer import infer
from xembody.normalize.conventions import (
    CommonEpisode,
    Conventions,
    GripperEncoding,
    StateConventions,
    to_foreign,
)

from .corpus import Variant, _matches, expected
from .sim_recordings import SimEpisode, clean_episode
from .synthetic import joint_episodes

COMMON = Conventions.common()
S, A = COMMON.state, COMMON.action
#: The state columns a layout case leaves with no right answer (none of them is a pose block).
LAYOUT = ("state.position_index", "state.rotation_index", "state.rotation")

Arrays = dict[str, np.ndarray]
#: Small datasets keep the cases cheap; the fits need at least MIN_FIT_ROWS rows.
EPISODES, STEPS = 4, 30


def _episodes(
    truth: Conventions | Callable[[int], Conventions],
    commons: Sequence[CommonEpisode],
    *,
    state: Callable[[np.ndarray, CommonEpisode], np.ndarray] | None = None,
    joints: bool = False,
) -> list[Arrays]:
    out = []
    for i, c in enumerate(commons):
        f = to_foreign(truth(i) if callable(truth) else truth, c)
        assert f.state is not None
        arrays = {"action": f.action, "state": f.state if state is None else state(f.state, c)}
        if joints:
            assert c.joints is not None
            arrays["joints"] = c.joints
        arrays["timestamps"] = np.asarray(c.timestamps)
        out.append(arrays)
    return out


def _audit(episodes: list[Arrays], robot: bool = False) -> dict[str, Finding]:
    from xembody.robots.registry import load_registry

    data = AuditData(
        "memory", "recordings", [AuditEpisode(f"ep{i}", **e) for i, e in enumerate(episodes)],
        fps=20.0, robot=load_registry()["panda"] if robot else None,
    )  # fmt: skip
    findings, _, _ = infer(data)
    return {f.field: f for f in findings}


def _false(found: dict[str, Finding], truth: Conventions, joints: bool, **more: Any) -> list[str]:
    """The determined findings that are not the truth (``more``: truths beyond the corpus's)."""
    want = {**expected(truth, Variant("case", truth, joints=joints)), **more}
    return [
        f"{name} = {f.answer!r} ({f.confidence}: {f.evidence}), truth {want[name]!r}"
        for name, f in found.items()
        if name in want and f.determined and not _matches(name, f.value, want[name])
    ]


def _undetermined(found: dict[str, Finding], *names: str) -> list[str]:
    """The ``names`` that are determined (each must be undetermined, with a reason, or not
    reported: a finding that follows from one left open, such as a missing column's range)."""
    bad = []
    for name in names:
        f = found.get(name)
        if f is None:
            continue
        if f.determined or not str(getattr(f.value, "reason", "")):
            bad.append(f"{name} = {f.answer!r} ({f.confidence}: {f.evidence})")
    return bad


@pytest.fixture(scope="module")
def commons() -> list[CommonEpisode]:
    return [c for c, _ in joint_episodes(EPISODES, STEPS, seed=3)]


# --- one axis of rotation: no Euler order --------------------------------------------------------


def test_rotations_about_one_axis_leave_the_euler_order_open() -> None:
    truth = Conventions(
        state=StateConventions(size=7, rotation="euler_zyx_intrinsic",
                               gripper=GripperEncoding(6, (0.0, 0.08))),
        action=replace(A, rotation="euler_yxz_extrinsic"),
    )  # fmt: skip
    commons = [c for c, _ in joint_episodes(EPISODES, STEPS, seed=1, single_axis=True)]
    found = _audit(_episodes(truth, commons))
    assert _false(found, truth, False) == []
    assert _undetermined(found, "action.rotation", "state.rotation") == []


# --- a gripper that never moves: no polarity -----------------------------------------------------


def test_a_gripper_that_never_moves_has_no_polarity(commons: list[CommonEpisode]) -> None:
    still = [
        CommonEpisode(c.poses, np.full(len(c.poses), c.gripper_width[0]),
                      np.ones(len(c.poses)), c.joints, c.timestamps)
        for c in commons
    ]  # fmt: skip
    truth = replace(
        COMMON, action=replace(A, gripper=GripperEncoding(6, (-1.0, 1.0), "closed_high"))
    )
    found = _audit(_episodes(truth, still))
    assert _false(found, truth, False) == []
    assert _undetermined(found, "action.gripper.polarity", "state.gripper.polarity") == []


# --- two column blocks that both move like a position --------------------------------------------


def _offset_copy(before: bool) -> Callable[[np.ndarray, CommonEpisode], np.ndarray]:
    def state(s: np.ndarray, c: CommonEpisode) -> np.ndarray:
        copy = s[:, :3] + np.array([0.1, -0.05, 0.02])  # an object held at the fingers
        parts = [copy, s] if before else [s[:, :7], copy, s[:, 7:]]
        return np.concatenate(parts, axis=1)

    return state


@pytest.mark.parametrize("before", [False, True], ids=["copy-after", "copy-before"])
def test_two_blocks_that_move_like_the_position(commons: list[CommonEpisode], before: bool) -> None:
    at = 3 if before else 0
    state = replace(S, size=11, position_index=at, rotation_index=at + 3,
                    gripper=GripperEncoding(10, S.gripper.range))  # fmt: skip
    found = _audit(_episodes(COMMON, commons, state=_offset_copy(before)))
    assert _false(found, replace(COMMON, state=state), False) == []


# --- joints before the pose (Berkeley UR5's robot_state), and joints with no pose ----------------


def test_joints_before_the_pose_are_not_read_as_a_pose(commons: list[CommonEpisode]) -> None:
    """Berkeley UR5's ``robot_state`` (joints, then the pose), with the joints and the robot
    (the replica in test_public_replicas.py has no joints)."""
    state = replace(S, size=15, position_index=7, rotation_index=10,
                    gripper=GripperEncoding(14, S.gripper.range))  # fmt: skip

    def joints_first(s: np.ndarray, c: CommonEpisode) -> np.ndarray:
        assert c.joints is not None
        return np.concatenate([c.joints, s], axis=1)

    found = _audit(_episodes(COMMON, commons, state=joints_first, joints=True), robot=True)
    assert _false(found, replace(COMMON, state=state), True) == []


def test_a_state_of_joints_only_is_no_pose(commons: list[CommonEpisode]) -> None:
    """A LeRobot-style state (joint positions and the gripper, no pose) and joint actions, with
    no joints key: the action kind and the layout cannot be told from an end-effector pose."""
    truth = replace(COMMON, action=replace(A, kind="joint_delta", size=8, joints_index=0,
                                           gripper=GripperEncoding(7)))  # fmt: skip

    def joints_only(s: np.ndarray, c: CommonEpisode) -> np.ndarray:
        assert c.joints is not None
        return np.concatenate([c.joints, np.asarray(c.gripper_width)[:, None] / 0.08], axis=1)

    found = _audit(_episodes(truth, commons, state=joints_only))
    assert found["action.kind"].value not in ("ee_delta", "ee_absolute"), found["action.kind"]
    assert _undetermined(found, *LAYOUT) == []


# --- a permuted state: no contiguous pose --------------------------------------------------------


def test_a_permuted_state_has_no_layout(commons: list[CommonEpisode]) -> None:
    order = [3, 0, 5, 1, 6, 2, 4, 7]  # position and quaternion interleaved, the gripper last
    found = _audit(_episodes(COMMON, commons, state=lambda s, c: s[:, order]))
    assert _undetermined(found, *LAYOUT) == []
    want = expected(COMMON, Variant("permuted", COMMON, joints=False))
    assert [n for n in want if n.startswith("state.") and found[n].determined
            and n not in ("state.gripper.index",)] == []  # fmt: skip
    assert _false(found, COMMON, False) == []


# --- heavy noise ---------------------------------------------------------------------------------


@pytest.mark.parametrize("sigma", [(0.002, 1.0), (0.01, 5.0)], ids=["2mm-1deg", "10mm-5deg"])
def test_heavy_state_noise_is_never_answered_wrongly(
    commons: list[CommonEpisode], sigma: tuple[float, float]
) -> None:
    truth = Conventions(
        state=StateConventions(size=7, rotation="euler_xzy_extrinsic",
                               gripper=GripperEncoding(6, (0.0, 0.08))),
        action=replace(A, frame="tool", rotation="rotvec"),
    )  # fmt: skip
    found = _audit(_episodes(truth, commons, state=_noisy(truth, sigma)))
    assert _false(found, truth, False) == []


def test_frames_fitted_to_noisy_poses_are_not_overstated(
    audit_sim: Mapping[str, Sequence[SimEpisode]],
) -> None:
    """The scripted robosuite episodes turn the hand little: with state noise below the
    residual the frames accept, the base's and the TCP's offsets trade off by millimetres, and
    the frames must not be stated more precisely than the data locate them."""
    from xembody.robots.registry import load_registry

    commons = [clean_episode(load_registry()["panda"], e) for e in audit_sim["panda"]]
    found = _audit(_episodes(COMMON, commons, state=_noisy(COMMON, (0.0005, 0.2), 0), joints=True),
                   robot=True)  # fmt: skip
    assert _false(found, COMMON, True) == []


def _noisy(
    truth: Conventions, sigma: tuple[float, float], seed: int = 7
) -> Callable[[np.ndarray, CommonEpisode], np.ndarray]:
    """The state of poses with Gaussian noise (position in m, rotation in degrees)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)

    def noisy(s: np.ndarray, c: CommonEpisode) -> np.ndarray:
        P = c.poses.copy()
        P[:, :3, 3] += rng.normal(0.0, sigma[0], (len(P), 3))
        turn = Rotation.from_rotvec(np.radians(rng.normal(0.0, sigma[1], (len(P), 3))))
        P[:, :3, :3] = turn.as_matrix() @ P[:, :3, :3]
        moved = CommonEpisode(P, c.gripper_width, c.gripper_open, c.joints, c.timestamps)
        state = to_foreign(truth, moved).state
        assert state is not None
        return state

    return noisy


# --- conventions mixed across episodes -----------------------------------------------------------

MIXED = {
    "action.lag": replace(COMMON, action=replace(A, lag=0)),
    "action.frame": replace(COMMON, action=replace(A, frame="tool")),
    "action.rotation": replace(COMMON, action=replace(A, rotation="euler_zyx_extrinsic")),
    "state.rotation": replace(COMMON, state=replace(S, rotation="quat_wxyz")),
}


@pytest.mark.parametrize(
    ("field", "share"),
    [("action.lag", 2), ("action.frame", 1), ("action.rotation", 2), ("state.rotation", 1)],
)
def test_mixed_conventions_are_named_or_left_open(
    commons: list[CommonEpisode], field: str, share: int
) -> None:
    """The first ``share`` episodes follow another convention: the finding of ``field`` is
    undetermined, or one of the two with the consistency finding naming episodes that differ;
    every other finding is the truth."""
    other = MIXED[field]
    found = _audit(_episodes(lambda i: other if i < share else COMMON, commons))
    f = found.get(field)
    rest = {k: v for k, v in found.items() if k != field}
    assert _false(rest, COMMON, False) == [], field
    if f is None or not f.determined:
        return
    truths = [expected(t, Variant("mixed", t, joints=False))[field] for t in (COMMON, other)]
    assert any(_matches(field, f.value, t) for t in truths), f"{field} = {f.answer!r}"
    consistency = found["consistency"]
    assert consistency.determined and consistency.value != "all episodes", (
        f"{field} = {f.answer!r} for every episode; {consistency.answer}: {consistency.evidence}"
    )


# --- too few steps to test anything --------------------------------------------------------------


@pytest.mark.parametrize("steps", [2, 3])
def test_an_episode_too_short_to_test_is_undetermined(
    commons: list[CommonEpisode], steps: int
) -> None:
    """Shorter than the lags the search tries: every motion test has no rows (no crash)."""
    c = commons[0]
    short = CommonEpisode(c.poses[5 : 5 + steps], c.gripper_width[5 : 5 + steps],
                          c.gripper_open[5 : 5 + steps], c.joints[5 : 5 + steps],  # type: ignore[index]
                          c.timestamps[5 : 5 + steps])  # fmt: skip
    found = _audit(_episodes(COMMON, [short]))
    assert _false(found, COMMON, False) == []
    assert _undetermined(found, "action.kind", "action.lag", "state.position_index") == []
