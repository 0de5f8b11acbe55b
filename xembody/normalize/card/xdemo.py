"""xdemo's own embodiment card: one per built config (``xdemo/<robot>``, ``xdemo/all``).

:func:`xdemo_card` states docs/conventions.md as a card: the 8-D state, the scaled 7-D delta
action, the joint state, the control rate, the cameras and every robot's URDF identity (SHA-256 of
the file). The builder writes it as ``embodiment.json`` into each config's version directory.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from xembody.normalize.card.model import (
    ActionSpec,
    CardError,
    EmbodimentCard,
    Frames,
    GripperField,
    JointsField,
    PositionField,
    RobotIdentity,
    RotationField,
    Slot,
    StateSpec,
)

if TYPE_CHECKING:
    from xembody.robots.config import RobotConfig


#: xdemo's stored scaling (docs/conventions.md, "7-D action"): 0.05 m and 0.5 rad per 1.0.
XDEMO_TRANSLATION_SCALE = 0.05


XDEMO_ROTATION_SCALE = 0.5


def urdf_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 (hex) of a URDF file's bytes: the card's identity of the robot's kinematics."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise CardError(f"{path}: cannot read the URDF to hash it ({exc.strerror})") from None


def robot_identity(config: RobotConfig) -> RobotIdentity:
    """The :class:`RobotIdentity` of a registry entry (its URDF hashed)."""
    return RobotIdentity(
        name=config.name,
        urdf=config.urdf,
        urdf_sha256=urdf_sha256(config.urdf_path),
        base_link=config.base_link,
        ee_link=config.ee_link,
        joint_names=config.joint_names,
        T_canonical_urdfbase=config.T_canonical_urdfbase,
        T_ee_tcp=config.T_ee_tcp,
        gripper_width_range=tuple(config.gripper.width_range),  # type: ignore[arg-type]
    )


XDEMO_FRAMES_BASE = (
    "canonical base frame: right-handed, origin at the robot's base mount, x forward (toward the "
    "workspace), y left, z up"
)


XDEMO_FRAMES_TCP = (
    "TCP: origin between the fingertips at the grasp point, z along the approach direction, y "
    "along the finger closing direction"
)


def xdemo_card(
    configs: Sequence[RobotConfig],
    name: str,
    *,
    cameras: Sequence[str] = ("image", "wrist_image"),
    pooled: bool | None = None,
) -> EmbodimentCard:
    """xdemo's own card for the config ``name`` (``xdemo/<robot>`` or ``xdemo/all``) of the
    robots ``configs``, for a build with ``cameras``.

    ``pooled`` (default: ``name`` ends with ``/all`` or there is more than one robot): the joint
    state is zero-padded to the largest DoF with ``observation/joint_state_mask``. The robots must
    share one control rate (xdemo resamples to it).
    """
    from xembody.normalize.rotations import Q_REF_XYZW
    from xembody.robots.transforms import Transform

    if not configs:
        raise CardError(f"xdemo card {name!r}: expected at least one robot, found none")
    rates = sorted({c.control_hz for c in configs})
    if len(rates) != 1:
        raise CardError(
            f"xdemo card {name!r}: the robots have control rates {rates} Hz; xdemo stores one"
        )
    if pooled is None:
        pooled = name.endswith("/all") or len(configs) > 1
    width_hi = max(c.gripper.width_range[1] for c in configs)
    width_lo = min(c.gripper.width_range[0] for c in configs)
    dof = max(c.dof for c in configs)
    q_ref = ", ".join(f"{v:g}" for v in Q_REF_XYZW)
    state = StateSpec(
        key="observation/state",
        size=8,
        position=PositionField(Slot("observation/state", (0, 3)), units="m",
                               description="TCP position in the canonical base frame"),
        rotation=RotationField(
            Slot("observation/state", (3, 7)),
            representation="quat_xyzw",
            description=f"TCP orientation, unit quaternion, sign with q . q_ref >= 0, q_ref = "
            f"[{q_ref}] (gripper down)",
        ),
        gripper=GripperField(
            Slot("observation/state", (7, 8)),
            quantity="width",
            range=(width_lo, max(width_hi, width_lo + 1e-6)),
            polarity="high_is_open",
            units="m",
            description="gap between the finger pads (0 = closed)",
        ),
        description="URDF forward kinematics of observation/joint_state",
    )  # fmt: skip
    action = ActionSpec(
        key="action",
        size=7,
        kind="ee_delta",
        lag=1,
        translation=PositionField(
            Slot("action", (0, 3)), units="m", mode="delta", frame="base",
            scale=XDEMO_TRANSLATION_SCALE, clip=(-1.0, 1.0),
            description="p[t+1] - p[t] in the canonical base frame, / 0.05 m, clipped to [-1, 1]",
        ),
        rotation=RotationField(
            Slot("action", (3, 6)), representation="euler", order="xyz", axes="extrinsic",
            units="rad", mode="delta", frame="base", scale=XDEMO_ROTATION_SCALE, clip=(-1.0, 1.0),
            description="R[t+1] R[t]^T as extrinsic x-y-z Euler angles (roll, pitch, yaw), "
            "/ 0.5 rad, clipped to [-1, 1]",
        ),
        gripper=GripperField(
            Slot("action", (6, 7)), quantity="opening", range=(0.0, 1.0),
            polarity="high_is_open", mode="absolute",
            description="commanded opening, 1 = open (80 mm or the gripper's widest), 0 = closed",
        ),
        description="the motion executed from step t to t+1",
    )  # fmt: skip
    joints = JointsField(
        Slot("observation/joint_state", (0, dof)),
        names=configs[0].joint_names if len(configs) == 1 and not pooled else (),
        units="rad",
        mask_key="observation/joint_state_mask" if pooled else None,
        description="native joint positions in the registry's joint order"
        + (", zero-padded to the largest DoF (mask: the real columns)" if pooled else ""),
    )
    camera_text = {
        "image": "third-person RGB, uint8 HxWx3, upright",
        "wrist_image": "eye-in-hand RGB, uint8 HxWx3, upright (zeros where the robot has none)",
    }
    return EmbodimentCard(
        name=name,
        description="xdemo: every robot's TCP state and SE(3) delta action in one convention "
        "(docs/conventions.md)",
        action=action,
        state=state,
        joints=joints,
        timestamps="observation/timestamp",
        control_hz=rates[0],
        robots=tuple(robot_identity(c) for c in configs),
        frames=Frames(
            base=XDEMO_FRAMES_BASE,
            tcp=XDEMO_FRAMES_TCP,
            T_canonical_base=Transform(),
            T_ee_tcp=Transform(),
        ),
        cameras={c: camera_text[c] for c in cameras if c in camera_text},
    )


def with_robot(card: EmbodimentCard, config: RobotConfig) -> EmbodimentCard:
    """``card`` naming the one robot ``config`` (its identity from the registry)."""
    return replace(card, robots=(robot_identity(config),))


__all__ = [
    "XDEMO_FRAMES_BASE",
    "XDEMO_FRAMES_TCP",
    "XDEMO_ROTATION_SCALE",
    "XDEMO_TRANSLATION_SCALE",
    "robot_identity",
    "urdf_sha256",
    "with_robot",
    "xdemo_card",
]
