"""xdemo's own embodiment card: one per built config (``xdemo/<robot>``, ``xdemo/all``).

:func:`xdemo_card` states docs/conventions.md as a card: the stored conventions
(:meth:`Conventions.xdemo`: the 8-D state, the 7-D delta action scaled by 0.05 m / 0.5 rad), the
feature keys, the joint state, the control rate, the cameras and every robot's URDF identity
(SHA-256 of the file). The builder writes it as ``embodiment.json`` into each config's version
directory.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from xembody.normalize.card.model import CardError, CardKeys, EmbodimentCard, RobotIdentity
from xembody.normalize.conventions import Conventions

if TYPE_CHECKING:
    from xembody.robots.config import RobotConfig

#: xdemo's feature keys (docs/conventions.md, "Dataset").
XDEMO_KEYS = CardKeys(
    state=("observation/state",),
    action=("action",),
    joints="observation/joint_state",
    timestamps="observation/timestamp",
    object_state="observation/object_state",
)
XDEMO_CAMERAS: dict[str, str] = {
    "image": "third-person RGB, uint8 HxWx3, upright",
    "wrist_image": "eye-in-hand RGB, uint8 HxWx3, upright (zeros where the robot has none)",
}


def urdf_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 (hex) of a URDF file's bytes: the card's identity of the robot's kinematics."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise CardError(f"{path}: cannot read the URDF to hash it ({exc.strerror})") from None


def robot_identity(config: RobotConfig) -> RobotIdentity:
    """The :class:`RobotIdentity` of a registry entry (its URDF hashed)."""
    lo, hi = config.gripper.width_range
    return RobotIdentity(
        name=config.name,
        urdf=config.urdf,
        urdf_sha256=urdf_sha256(config.urdf_path),
        base_link=config.base_link,
        ee_link=config.ee_link,
        joint_names=config.joint_names,
        T_canonical_urdfbase=config.T_canonical_urdfbase,
        T_ee_tcp=config.T_ee_tcp,
        gripper_width_range=(float(lo), float(hi)),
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
    state is zero-padded to the largest DoF, ``observation/joint_state_mask`` marking the real
    columns. The robots must share one control rate (xdemo resamples to it).
    """
    if not configs:
        raise CardError(f"xdemo card {name!r}: expected at least one robot, found none")
    rates = sorted({c.control_hz for c in configs})
    if len(rates) != 1:
        raise CardError(
            f"xdemo card {name!r}: the robots have control rates {rates} Hz; xdemo stores one"
        )
    unknown = [c for c in cameras if c not in XDEMO_CAMERAS]
    if unknown:
        raise CardError(
            f"xdemo card {name!r}: cameras {unknown} are not xdemo's {list(XDEMO_CAMERAS)}"
        )
    if pooled is None:
        pooled = name.endswith("/all") or len(configs) > 1
    keys = replace(XDEMO_KEYS, joints_mask="observation/joint_state_mask" if pooled else None)
    return EmbodimentCard(
        name=name,
        conventions=replace(Conventions.xdemo(), control_hz=rates[0]),
        keys=keys,
        robots=tuple(robot_identity(c) for c in configs),
        cameras={c: XDEMO_CAMERAS[c] for c in cameras},
        description=(
            "xdemo: every robot's TCP state (URDF forward kinematics of the joints) and the "
            "executed SE(3) delta action in one convention (docs/conventions.md); the action is "
            "clipped to [-1, 1] after scaling"
        ),
    )


def with_robot(card: EmbodimentCard, config: RobotConfig) -> EmbodimentCard:
    """``card`` naming the one robot ``config`` (its identity from the registry)."""
    return replace(card, robots=(robot_identity(config),))


__all__ = [
    "XDEMO_CAMERAS",
    "XDEMO_KEYS",
    "robot_identity",
    "urdf_sha256",
    "with_robot",
    "xdemo_card",
]
