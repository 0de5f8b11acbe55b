"""The convention vocabulary: every representation round-trips, cards round-trip, bad cards fail."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from xembody.errors import ConfigError
from xembody.normalize import conventions as cv
from xembody.normalize.rotations import (
    ROTATION_REPRESENTATIONS,
    ROTATION_SIZES,
    decode_rotation,
    encode_rotation,
)
from xembody.robots.transforms import Transform


def _episode(steps: int = 40, seed: int = 0) -> cv.CommonEpisode:
    rng = np.random.default_rng(seed)
    rot = Rotation.from_rotvec([np.pi, 0, 0]) * Rotation.from_rotvec(
        np.cumsum(rng.normal(0, 0.03, (steps, 3)), axis=0)
    )
    poses = np.zeros((steps, 4, 4))
    poses[:, :3, :3] = rot.as_matrix()
    poses[:, :3, 3] = np.array([0.45, 0.0, 0.1]) + np.cumsum(
        rng.normal(0, 0.01, (steps, 3)), axis=0
    )
    poses[:, 3, 3] = 1
    command = (np.arange(steps) < steps // 2).astype(float)
    width = 0.08 * np.clip(np.convolve(command, np.ones(5) / 5, mode="same"), 0, 1)
    return cv.CommonEpisode(poses, width, command, timestamps=np.arange(steps) / 20.0)


@pytest.mark.parametrize("rep", ROTATION_REPRESENTATIONS)
def test_every_representation_round_trips(rep: str) -> None:
    R = Rotation.random(200, random_state=1).as_matrix()
    for unit in ("rad", "deg"):
        values = encode_rotation(R, rep, unit)
        assert values.shape == (200, ROTATION_SIZES[rep])
        np.testing.assert_allclose(decode_rotation(values, rep, unit), R, atol=1e-9)


def test_euler_names_follow_scipy_sequences() -> None:
    R = Rotation.random(50, random_state=2)
    np.testing.assert_allclose(
        encode_rotation(R.as_matrix(), "euler_zyx_intrinsic"), R.as_euler("ZYX"), atol=1e-12
    )
    np.testing.assert_allclose(
        encode_rotation(R.as_matrix(), "euler_xyz_extrinsic", "deg"),
        R.as_euler("xyz", degrees=True),
        atol=1e-9,
    )
    q = encode_rotation(R.as_matrix(), "quat_wxyz")
    np.testing.assert_allclose(q, R.as_quat(canonical=True, scalar_first=True), atol=1e-12)


VARIANTS = {
    "common": cv.Conventions.common(),
    "xdemo": cv.Conventions.xdemo(),
    "wxyz_cm_tool_lag0": cv.Conventions(
        state=cv.StateConventions(
            size=9,
            position_index=1,
            position_unit="cm",
            rotation_index=4,
            rotation="quat_wxyz",
            quat_sign="w_nonneg",
            gripper=cv.GripperEncoding(0, (0.0, 1.0), "closed_high"),
        ),
        action=cv.ActionConventions(
            size=8,
            lag=0,
            frame="tool",
            translation_unit="mm",
            rotation="euler_zyx_intrinsic",
            rotation_unit="deg",
            gripper=cv.GripperEncoding(7, (-1.0, 1.0), "closed_high"),
        ),
    ),
    "euler_state_rot6d_action_frames": cv.Conventions(
        state=cv.StateConventions(
            size=7,
            rotation="euler_zxz_extrinsic",
            rotation_unit="deg",
            gripper=cv.GripperEncoding(6, (0.0, 0.08), "open_high"),
            base=Transform((0.1, -0.2, 0.3), tuple(Rotation.from_euler("z", 0.4).as_quat())),
            tcp=Transform((0.0, 0.0, 0.05), tuple(Rotation.from_euler("z", np.pi / 2).as_quat())),
        ),
        action=cv.ActionConventions(
            size=10,
            rotation="rot6d",
            translation_scaling=cv.Scaling((0.02, 0.03, 0.04), (0.001, -0.002, 0.0), "mean_std"),
            gripper=cv.GripperEncoding(9, mode="toggle"),
        ),
    ),
    "no_state_gripper": cv.Conventions(
        state=cv.StateConventions(size=7, gripper=cv.GripperEncoding(None)),
        action=cv.ActionConventions(rotation="rotvec", rotation_unit="deg"),
    ),
    "absolute_matrix_lag2_delta_gripper": cv.Conventions(
        state=cv.StateConventions(
            size=13, rotation="matrix", gripper=cv.GripperEncoding(12, (0, 1))
        ),
        action=cv.ActionConventions(
            size=8,
            kind="ee_absolute",
            lag=2,
            rotation="quat_xyzw",
            gripper=cv.GripperEncoding(7, (0.0, 2.0), "open_high", "delta"),
        ),
    ),
}


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_to_common_inverts_to_foreign(name: str) -> None:
    conventions = VARIANTS[name]
    episode = _episode()
    foreign = cv.to_foreign(conventions, episode)
    assert foreign.state is not None and foreign.state.shape[1] == conventions.state.size
    assert foreign.action.shape == (episode.num_steps, conventions.action.size)
    back = cv.to_common(conventions, foreign)
    np.testing.assert_allclose(back.poses, episode.poses, atol=1e-9)
    if conventions.state.gripper.index is not None:
        assert back.gripper_width is not None
        np.testing.assert_allclose(back.gripper_width, episode.gripper_width, atol=1e-12)
        lag = conventions.action.lag
        assert isinstance(lag, int) and back.gripper_open is not None
        inner = slice(max(0, lag - 1), episode.num_steps - 1)  # the rows the lag keeps
        np.testing.assert_allclose(back.gripper_open[inner], episode.gripper_open[inner])


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_action_motion_recovers_the_common_motion(name: str) -> None:
    from xembody.normalize.actions import relative_rotations

    conventions = VARIANTS[name]
    episode = _episode()
    foreign = cv.to_foreign(conventions, episode)
    poses = cv.to_common(conventions, foreign).poses
    dp, R_delta, valid = cv.action_motion(conventions, foreign, poses)
    lag = conventions.action.lag
    assert isinstance(lag, int)
    expect_valid = np.zeros(episode.num_steps, bool)
    expect_valid[max(0, lag - 1) : episode.num_steps - 1] = True  # rows t + lag - 1 in 0..T-2
    np.testing.assert_array_equal(valid, expect_valid)
    P = episode.poses
    np.testing.assert_allclose(dp[valid], (P[1:, :3, 3] - P[:-1, :3, 3])[valid[:-1]], atol=1e-9)
    np.testing.assert_allclose(R_delta[valid], relative_rotations(P[:, :3, :3])[valid[:-1]],
                               atol=1e-9)  # fmt: skip
    np.testing.assert_allclose(R_delta[~valid], np.eye(3)[None].repeat((~valid).sum(), 0))


def test_common_ee_delta_is_the_xembody_action() -> None:
    from xembody.normalize.actions import actions_from_poses

    episode = _episode()
    foreign = cv.to_foreign(cv.Conventions.common(), episode)
    raw = actions_from_poses(episode.poses, episode.gripper_open)
    np.testing.assert_allclose(foreign.action[:-1], raw, atol=1e-12)
    np.testing.assert_allclose(foreign.action[-1, :6], 0.0)
    xdemo = cv.to_foreign(cv.Conventions.xdemo(), episode)
    np.testing.assert_allclose(xdemo.action[:-1, :3], raw[:, :3] / 0.05, atol=1e-12)
    np.testing.assert_allclose(xdemo.action[:-1, 3:6], raw[:, 3:6] / 0.5, atol=1e-12)


def test_joint_kinds_write_joint_motion() -> None:
    episode = _episode()
    q = np.cumsum(np.full((episode.num_steps, 3), 0.01), axis=0)
    with_joints = cv.CommonEpisode(episode.poses, episode.gripper_width, episode.gripper_open, q)
    for kind, expect in (
        ("joint_absolute", q[1:]),
        ("joint_delta", np.diff(q, axis=0)),
        ("joint_velocity", np.diff(q, axis=0) * 20.0),
    ):
        c = cv.Conventions(
            action=cv.ActionConventions(size=4, kind=kind, gripper=cv.GripperEncoding(3))
        )
        out = cv.to_foreign(c, with_joints).action
        np.testing.assert_allclose(out[:-1, :3], expect, atol=1e-12)
    with pytest.raises(ConfigError, match="needs the episode's joints"):
        cv.to_foreign(cv.Conventions(action=cv.ActionConventions(kind="joint_delta")), episode)


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_dict_round_trip_through_json(name: str) -> None:
    conventions = VARIANTS[name]
    data = json.loads(json.dumps(conventions.to_dict()))
    assert cv.Conventions.from_dict(data) == conventions


def test_undetermined_fields_are_named_and_refused() -> None:
    c = cv.Conventions(
        state=cv.StateConventions(rotation=cv.Undetermined("rotations never leave one axis")),
        action=cv.ActionConventions(
            gripper=cv.GripperEncoding(6, polarity=cv.Undetermined("no state"))
        ),
    )
    assert c.undetermined() == {
        "state.rotation": "rotations never leave one axis",
        "action.gripper.polarity": "no state",
    }
    back = cv.Conventions.from_dict(json.loads(json.dumps(c.to_dict())))
    assert back == c
    foreign = cv.to_foreign(cv.Conventions.common(), _episode())
    with pytest.raises(ConfigError, match=r"^state.rotation: undetermined \(rotations never"):
        cv.to_common(c, foreign)


def test_bad_cards_name_the_field() -> None:
    data = cv.Conventions.common().to_dict()
    data["action"]["rotation"] = "euler_xyz"
    with pytest.raises(ConfigError, match=r"action.rotation: expected one of .*did you mean"):
        cv.Conventions.from_dict(data)
    data = cv.Conventions.common().to_dict()
    data["state"]["colour"] = 1
    with pytest.raises(ConfigError, match=r"^state.colour: unknown field"):
        cv.Conventions.from_dict(data)
    with pytest.raises(ConfigError, match=r"state.rotation_index: columns 3..6 do not fit"):
        cv.StateConventions(size=6)
    with pytest.raises(ConfigError, match=r"gripper.range: expected finite lo < hi"):
        cv.GripperEncoding(0, (1.0, 0.0))
