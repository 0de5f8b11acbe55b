"""One common gripper command for every robosuite gripper: the target gap, on one physical scale.

robosuite's grippers integrate the *sign* of their command (``current_action += speed *
sign(a)``), so a robosuite gripper only knows "open fully" and "close fully", and "fully open" is
99 mm on a Robotiq 2F-85 but 79 mm on panda's hand. The common action's gripper value is instead
an opening on one physical scale (docs/conventions.md, "Gripper"): "open" (``o >= 0.5``) is a gap
of ``OPENING_SCALE_M`` (80 mm, or the gripper's widest) on every gripper, "closed" (``o < 0.5``)
presses fully. :class:`GripperServo` turns it into robosuite's normalized actuator command:

- each gripper is calibrated once (per process) in free space: its command vectors fully open
  (``c_open``) and fully closed (``c_closed``), and the gap at commands ``c_open + t (c_closed -
  c_open)`` for ``t`` in ``[0, 1]``, swept slowly both ways (:func:`calibrate_gripper`);
- the open gap is looked up in that table; closed is ``t = 1``, the full command, as robosuite's
  own close;
- ``t`` moves towards its target by at most :data:`SERVO_SPEED` per control step, robosuite's own
  rate (0.2 per step over its [-1, 1] range).

The environment writes the command into ``gripper.current_action`` and sends 0 as robosuite's
gripper action, which leaves it unchanged (``sign(0) = 0``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from xembody.normalize.gripper import OPENING_SCALE_M

#: change of the command fraction ``t`` per control step (full travel in 10 steps)
SERVO_SPEED = 0.1
#: commanded openings below this close the fingers fully (pressing on what they hold), at or above
#: it they open to the common open gap: the execution is binary, as robosuite's own gripper
#: command (its sign) and the consumers' binarized gripper actions (OpenVLA, Octo) are. With a
#: continuous target gap, a BC policy's small opening at the grasp asks for a gap narrower than
#: the cube but presses with only a fraction of the force, and the cube slips.
CLOSE_BELOW = 0.5


@dataclass(frozen=True)
class GripperCalibration:
    """Free-space command -> gap table of one robosuite gripper.

    ``c_open``, ``c_closed``: robosuite command vectors (``gripper.current_action``) that hold the
    fingers fully open / fully closed; ``t  # (K,)`` increasing from 0 to 1 and ``gap  # (K,)``
    the settled pad gap (m) at ``c_open + t (c_closed - c_open)``, non-increasing.
    """

    c_open: np.ndarray
    c_closed: np.ndarray
    t: np.ndarray
    gap: np.ndarray

    def command(self, t: float) -> np.ndarray:
        return self.c_open + float(t) * (self.c_closed - self.c_open)

    def t_for_gap(self, gap: float) -> float:
        """The command fraction whose free-space gap is ``gap`` (clipped to the table)."""
        return float(np.interp(gap, self.gap[::-1], self.t[::-1]))

    def t_of_command(self, c: np.ndarray) -> float:
        """The fraction of a command vector (its first entry), e.g. robosuite's reset zeros."""
        span = float(self.c_closed[0] - self.c_open[0])
        return float(np.clip((float(c[0]) - float(self.c_open[0])) / span, 0.0, 1.0))


def calibrate_gripper(
    set_command: Callable[[np.ndarray], None],
    drive: Callable[[float], np.ndarray],
    gap_after_step: Callable[[], float],
    steps: int = 100,
) -> GripperCalibration:
    """Measure a :class:`GripperCalibration` with the arm held still.

    ``drive(sign)`` commands robosuite's own open (-1) or close (+1) until the fingers settle and
    returns ``gripper.current_action``; ``set_command(c)`` sets the command;
    ``gap_after_step()`` runs one control step and returns the pad gap (m). The command is swept
    slowly closed and back open (``steps`` control steps each way) and the two sweeps are
    averaged, which cancels the fingers' lag behind a moving command.
    """
    c_closed = np.array(drive(1.0), dtype=np.float64)
    c_open = np.array(drive(-1.0), dtype=np.float64)
    ts = np.linspace(0.0, 1.0, steps + 1)
    closing = []
    for t in ts:
        set_command(c_open + t * (c_closed - c_open))
        closing.append(gap_after_step())
    opening = []
    for t in ts[::-1]:
        set_command(c_open + t * (c_closed - c_open))
        opening.append(gap_after_step())
    gap = 0.5 * (np.array(closing) + np.array(opening[::-1]))
    gap = np.minimum.accumulate(gap)  # free-space gap does not grow with the command
    drive(-1.0)
    return GripperCalibration(c_open=c_open, c_closed=c_closed, t=ts, gap=gap)


@dataclass
class GripperServo:
    """The command fraction ``t`` (0 = open, 1 = closed) of one gripper, moved per step."""

    calibration: GripperCalibration
    t: float = 0.0

    def target(self, opening: float) -> float:
        """Command fraction for a commanded opening in [0, 1]: below :data:`CLOSE_BELOW` fully
        closed (pressing), else open to ``OPENING_SCALE_M`` (or the gripper's widest)."""
        if float(opening) < CLOSE_BELOW:
            return 1.0
        return self.calibration.t_for_gap(OPENING_SCALE_M)

    def step(self, opening: float) -> np.ndarray:
        """Move towards ``opening`` by at most :data:`SERVO_SPEED`; the robosuite command."""
        self.t += float(np.clip(self.target(opening) - self.t, -SERVO_SPEED, SERVO_SPEED))
        return self.calibration.command(self.t)

    @property
    def native(self) -> float:
        """The command in robosuite's scale: -1 = fully open, +1 = fully closed."""
        return 2.0 * self.t - 1.0


__all__ = [
    "CLOSE_BELOW",
    "SERVO_SPEED",
    "GripperCalibration",
    "GripperServo",
    "calibrate_gripper",
]
