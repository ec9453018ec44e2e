"""The hand's timing: open while the arm approaches, closing so as to finish at the catch."""

from __future__ import annotations

import numpy as np


class Hand:
    """Finger position targets, moved at the fingers' speed toward the open or closed pose.

    Args:
        fingers_open, fingers_closed: the two poses [rad], shape (6,).
        finger_speed: finger joint speed when closing [rad/s].
        close_lead_s: extra time before the predicted catch to start closing [s].
        enabled: False keeps the fingers open (an experiment without a hand).
        dt_s: the control period [s].
    """

    def __init__(self, fingers_open, fingers_closed, finger_speed, close_lead_s, enabled, dt_s):
        self.fingers_open = np.array(fingers_open, dtype=float)
        self.fingers_closed = np.array(fingers_closed, dtype=float)
        self.step_rad = finger_speed * dt_s
        self.close_lead_s, self.enabled = close_lead_s, enabled
        self.closing_time_s = float(
            np.max(np.abs(np.subtract(fingers_closed, fingers_open))) / finger_speed
        )
        self.reset()

    def reset(self) -> None:
        """Open, before a new throw."""
        self.t_close_s = None
        self._target = self.fingers_open.copy()
        self._goal = self._target.copy()
        self._settled = False

    def close_if_due(self, time_s: float, time_to_catch_s: float) -> None:
        """Start closing when the catch is due within the fingers' closing time (and lead)."""
        if self.t_close_s is None and self.enabled:
            if time_to_catch_s <= self.closing_time_s + self.close_lead_s:
                self.close_now(time_s)

    def close_now(self, time_s: float) -> None:
        """Start closing now (the ball is already in the hand)."""
        if self.t_close_s is None and self.enabled:
            self.t_close_s = time_s
            self._goal = self.fingers_closed.copy()
            self._settled = False

    @property
    def settled(self) -> bool:
        """Whether the targets have reached their goal pose (they no longer move)."""
        return self._settled

    def targets(self) -> np.ndarray:
        """This cycle's finger targets [rad], one step nearer the goal pose."""
        if not self._settled:
            step = self.step_rad
            self._target += np.clip(self._goal - self._target, -step, step)
            # At the goal, the step would add zeros: skip it from now on.
            self._settled = self._target.tolist() == self._goal.tolist()
        return self._target.copy()
