"""From the scaled common action to a tracked target TCP pose (pure numpy, no simulator).

robosuite's delta OSC adds each command to the *achieved* pose, so the achieved displacement of
one command differs between robots. :class:`TargetPoseTracker` instead keeps a target TCP pose in
the canonical base frame and moves it by each commanded delta; the simulator's controller is then
driven towards that target (absolute pose goals). Integration follows docs/conventions.md:

- translation: ``p_target += a[0:3] * translation_bound`` (canonical base frame, metres);
- rotation: ``R_target = R_delta @ R_target`` with ``R_delta`` the extrinsic x-y-z Euler angles
  ``a[3:6] * rotation_bound`` (radians).

The pose sent to the controller is the target plus ``lead_steps`` times the target's last
per-step change (velocity feed-forward): it cancels the tracking lag of a moving target and has
no effect once the target stops.

The target never runs further than ``max_lead`` metres / ``max_lead_rot`` radians ahead of the
achieved pose (anti wind-up when an arm is blocked by contact or joint limits).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from xembody.normalize.actions import decode_rotation_delta
from xembody.normalize.rotations import matrix_to_rotvec, rotation_angle, rotvec_to_matrix
from xembody.normalize.scaling import ROTATION_BOUND_RAD, TRANSLATION_BOUND_M


@dataclass
class TargetPoseTracker:
    """Keeps ``T_canonical_target  # (4, 4)``, the TCP pose the controller is driven towards."""

    translation_bound: float = TRANSLATION_BOUND_M
    rotation_bound: float = ROTATION_BOUND_RAD
    max_lead: float = 0.10
    max_lead_rot: float = 0.6
    workspace: tuple[tuple[float, float], ...] | None = None
    lead_steps: float = 1.0

    def __post_init__(self) -> None:
        self.T_target = np.eye(4)
        self.T_previous = np.eye(4)

    def reset(self, T_canonical_tcp: np.ndarray) -> None:
        """Start tracking from the achieved pose ``T_canonical_tcp  # (4, 4)``."""
        self.T_target = np.array(T_canonical_tcp, dtype=np.float64)
        self.T_previous = self.T_target.copy()

    def command_pose(self) -> np.ndarray:
        """``T_canonical_command  # (4, 4)``: the target with velocity feed-forward."""
        T = self.T_target.copy()
        T[:3, 3] += self.lead_steps * (self.T_target[:3, 3] - self.T_previous[:3, 3])
        rv = matrix_to_rotvec(self.T_target[:3, :3] @ self.T_previous[:3, :3].T)
        T[:3, :3] = rotvec_to_matrix(self.lead_steps * rv) @ self.T_target[:3, :3]
        return T

    def update(self, action: np.ndarray, T_canonical_tcp: np.ndarray) -> np.ndarray:
        """Move the target by the scaled action ``(7,)`` (gripper ignored); return the target.

        ``T_canonical_tcp  # (4, 4)`` is the achieved pose, used only for the lead limit.
        """
        a = np.clip(np.asarray(action, dtype=np.float64)[:6], -1.0, 1.0)
        T = self.T_target.copy()
        p = T[:3, 3] + a[:3] * self.translation_bound
        if self.workspace is not None:
            lo = np.array([w[0] for w in self.workspace])
            hi = np.array([w[1] for w in self.workspace])
            p = np.clip(p, lo, hi)
        achieved_p = T_canonical_tcp[:3, 3]
        lead = p - achieved_p
        dist = float(np.linalg.norm(lead))
        if dist > self.max_lead:
            p = achieved_p + lead * (self.max_lead / dist)
        R = decode_rotation_delta(a[3:] * self.rotation_bound, "rpy") @ T[:3, :3]
        R_achieved = T_canonical_tcp[:3, :3]
        R_lead = R @ R_achieved.T
        angle = float(rotation_angle(R_lead))
        if angle > self.max_lead_rot:
            rv = matrix_to_rotvec(R_lead)
            R = rotvec_to_matrix(rv * (self.max_lead_rot / angle)) @ R_achieved
        # re-orthonormalize against drift of repeated products
        u, _, vt = np.linalg.svd(R)
        T[:3, :3] = u @ vt
        T[:3, 3] = p
        self.T_previous = self.T_target
        self.T_target = T
        return T.copy()
