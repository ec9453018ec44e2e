"""Joint limits as a hard constraint on every reference the controller tracks.

:class:`LimitShield` sits between a phase's reference and the servo. Where the reference is
safely inside the limits it passes unchanged: inside ``[q_min + margin, q_max − margin]``,
and able to stop before the limit at the shield's deceleration
(``q̇²/2a`` short of it). Where it is not, that joint's reference brakes at that deceleration
and stops at the latest at the margin, and holds there until the phase's reference comes
back inside and turns away from the limit; the reference then rejoins it. So the
reference never leaves the limits, never exceeds the speed limits, and always keeps the
distance it needs to stop (position-aware braking). Reference speeds are clipped to
``±q̇_max`` (the arm's own speed is the servo's: the actuators saturate it).
"""

from __future__ import annotations

import itertools

import numpy as np

from catchmap.arm.robot import Robot
from catchmap.control.servo import Reference

# How far inside the URDF's limits references stay [rad]: the servo's tracking error.
LIMIT_MARGIN_RAD = 0.05


def braking_deceleration(robot: Robot, torque_fraction: float) -> np.ndarray:
    """Per joint, the deceleration ``torque_fraction · τ_max / M_ii`` at the arm's largest
    inertia over a grid of poses within the limits [rad/s²], shape (m,)."""
    grid = [np.linspace(lo, hi, 5) for lo, hi in zip(robot.q_min[1:], robot.q_max[1:], strict=True)]
    largest = np.zeros(robot.nq)
    for rest in itertools.product(*grid):
        q = np.array((0.0, *rest))
        largest = np.maximum(largest, np.diag(robot.mass_matrix(q)))
    return torque_fraction * robot.tau_max / largest


class LimitShield:
    """Keeps a stream of references inside the joint limits (see the module's docstring).

    Args:
        robot: the arm (position and speed limits). decel: braking deceleration per joint
            [rad/s²], shape (m,). dt_s: the control period [s]. margin: distance kept from
            the URDF's limits [rad].
    """

    def __init__(self, robot: Robot, decel: np.ndarray, dt_s: float, margin=LIMIT_MARGIN_RAD):
        self.low, self.high = robot.q_min + margin, robot.q_max - margin
        self.qd_max, self.decel, self.dt_s = robot.qd_max, np.asarray(decel, float), dt_s
        self.reset()

    def reset(self) -> None:
        """No reference yet, no joint held back."""
        self._last: Reference | None = None
        self.engaged = np.zeros(len(self.low), dtype=bool)

    def safe(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Per joint: inside the limits and able to stop before them in time."""
        stopped_at = q + qd * np.abs(qd) / (2.0 * self.decel)  # braking from now
        return (np.minimum(q, stopped_at) >= self.low) & (np.maximum(q, stopped_at) <= self.high)

    def shape(self, ref: Reference) -> tuple[Reference, bool]:
        """The reference to track, and whether it differs from ``ref``."""
        last = self._last
        changed = not (np.abs(ref.qd) <= self.qd_max).all()
        if changed:
            ref = Reference(ref.q, np.clip(ref.qd, -self.qd_max, self.qd_max), ref.qdd)
        ok = self.safe(ref.q, ref.qd)
        if last is not None and self.engaged.any():
            # A held joint rejoins once the phase's reference is safe again and back on the
            # inner side of where it is held.
            outward = np.sign(last.q - 0.5 * (self.low + self.high))
            self.engaged &= ~(ok & (np.sign(ref.q - last.q) == -outward))
        self.engaged |= ~ok
        if not self.engaged.any():
            self._last = ref
            return ref, changed
        start = last if last is not None else self._clipped_start(ref)
        braked = self._brake(start)
        q, qd, qdd = (
            np.where(self.engaged, b, a)
            for a, b in zip((ref.q, ref.qd, ref.qdd), braked, strict=True)
        )
        self._last = Reference(q, qd, qdd)
        return self._last, True

    def _clipped_start(self, ref: Reference) -> Reference:
        """A first reference already unsafe: inside the limits, at a speed it can stop from."""
        q = np.clip(ref.q, self.low, self.high)
        room = np.where(ref.qd > 0, self.high - q, q - self.low)
        speed = np.minimum(np.abs(ref.qd), np.sqrt(2.0 * self.decel * np.maximum(room, 0.0)))
        return Reference(q, np.sign(ref.qd) * speed, ref.qdd)

    def _brake(self, last: Reference) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One period of braking from the last reference, stopping inside the limits."""
        dt = self.dt_s
        qd0 = last.qd
        qd1 = np.sign(qd0) * np.maximum(np.abs(qd0) - self.decel * dt, 0.0)
        q1 = last.q + 0.5 * (qd0 + qd1) * dt
        clipped = (q1 < self.low) | (q1 > self.high)
        q1 = np.clip(q1, self.low, self.high)
        qd1 = np.where(clipped, 0.0, qd1)
        return q1, qd1, (qd1 - qd0) / dt
