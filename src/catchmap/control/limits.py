"""Joint limits as a hard constraint on every reference the controller tracks, and on the
arm that tracks it.

:class:`LimitShield` sits between a phase's reference and the servo. Where the reference is
safely inside the limits it passes unchanged: inside ``[q_min + margin, q_max − margin]``,
and able to stop before the limit at the shield's deceleration
(``q̇²/2a`` short of it). Where it is not, that joint's reference brakes at that deceleration
and stops at the latest at the margin, and holds there until the phase's reference comes
back inside and turns away from the limit; the reference then rejoins it. So the
reference never leaves the limits, never exceeds the speed limits, and always keeps the
distance it needs to stop (position-aware braking). Reference speeds are clipped to
``±q̇_max`` (the arm's own speed is the servo's: the actuators saturate it).

References plan their stops at the deceleration a joint has braking on its own
(:func:`braking_deceleration`). The arm cannot always follow: when other joints brake or
saturate too, their inertial coupling, gravity and the velocity terms take part of its
torque, and it runs ahead of its reference (the 10,000-throw campaign found joints up to
0.084 rad beyond their limits that way, with every reference inside). So the measured arm
is checked as well, against the URDF's limits less ``arm_margin``:

1. at :func:`coupled_deceleration`, a deceleration it has in every pose, the velocity
   terms aside (cheap: most cycles end here);
2. where that fails, at :meth:`LimitShield.stop_deceleration`, what a stop of every joint
   at once has in this very pose and at this speed, the joints at risk paying for gravity,
   the velocity terms and the others' braking.

If the arm could not stop inside its limits even then, every joint stops, from where the
arm is (not where its reference was), at that deceleration, re-planned each cycle while
the danger lasts (``stopping``; ``stopped_for`` names the joint).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from catchmap.arm.robot import Robot
from catchmap.control.servo import Reference

# How far inside the URDF's limits references stay [rad]: the servo's tracking error.
LIMIT_MARGIN_RAD = 0.05
# How far inside them the measured arm is held [rad].
ARM_MARGIN_RAD = 0.01


def _grid_poses(robot: Robot) -> list[np.ndarray]:
    """Poses on a 5⁴ grid within the limits (J1 at 0: it does not change the dynamics)."""
    grid = [np.linspace(lo, hi, 5) for lo, hi in zip(robot.q_min[1:], robot.q_max[1:], strict=True)]
    return [np.array((0.0, *rest)) for rest in itertools.product(*grid)]


def braking_deceleration(robot: Robot, torque_fraction: float) -> np.ndarray:
    """Per joint, the deceleration ``torque_fraction · τ_max / M_ii`` at the arm's largest
    inertia over a grid of poses within the limits [rad/s²], shape (m,): what one joint
    has braking on its own."""
    largest = np.max([np.diag(robot.mass_matrix(q)) for q in _grid_poses(robot)], axis=0)
    return torque_fraction * robot.tau_max / largest


def coupled_deceleration(robot: Robot, torque_fraction: float) -> np.ndarray:
    """Per joint, a deceleration [rad/s²], shape (m,), that every joint has at the same
    time, in every pose of the grid, on ``torque_fraction · τ_max``.

    It is ``λ ·`` :func:`braking_deceleration`, with the largest λ ≤ 1 for which
    ``|M(q)| a + |g(q)| ≤ torque_fraction · τ_max`` at every grid pose: the inertial
    coupling of the other joints' braking and gravity are paid for first, and the rest of
    the torque (``1 − torque_fraction``) is left for the velocity terms.
    """
    alone = braking_deceleration(robot, torque_fraction)
    budget = torque_fraction * robot.tau_max
    scale = 1.0
    for q in _grid_poses(robot):
        left = budget - np.abs(robot.gravity(q))
        scale = min(scale, float(np.min(left / (np.abs(robot.mass_matrix(q)) @ alone))))
    if not scale > 0.0:
        raise ValueError(f"torque_fraction {torque_fraction} leaves no torque to brake with")
    return scale * alone


class LimitShield:
    """Keeps a stream of references inside the joint limits (see the module's docstring).

    Args:
        robot: the arm (position, speed and torque limits, dynamics). decel: braking
            deceleration per joint [rad/s²], shape (m,), that references plan their stops
            with (:func:`braking_deceleration`). dt_s: the control period [s]. margin:
            distance references keep from the URDF's limits [rad].
        arm_decel: a deceleration the measured arm has in every pose with every joint
            braking, the velocity terms aside [rad/s²] (:func:`coupled_deceleration`;
            default ``decel``): where the arm can stop inside its limits at it, no closer
            look is needed.
        arm_margin: distance the measured arm is held from the URDF's limits [rad].
        torque_fraction: share of the torque limits a stop of the arm may plan with.

    Attributes: ``engaged`` (per joint: its reference is held back), ``stopping`` (the
    measured arm is being stopped), ``stopped_for`` (the first joint that made it stop, or
    None).
    """

    def __init__(
        self,
        robot: Robot,
        decel: np.ndarray,
        dt_s: float,
        margin: float = LIMIT_MARGIN_RAD,
        arm_decel: np.ndarray | None = None,
        arm_margin: float = ARM_MARGIN_RAD,
        torque_fraction: float = 0.8,
    ) -> None:
        self.robot, self.dt_s = robot, dt_s
        self.low, self.high = robot.q_min + margin, robot.q_max - margin
        self.arm_low, self.arm_high = robot.q_min + arm_margin, robot.q_max - arm_margin
        self.qd_max, self.decel = robot.qd_max, np.asarray(decel, float)
        self.arm_decel = self.decel if arm_decel is None else np.asarray(arm_decel, float)
        self._budget = torque_fraction * robot.tau_max
        self._floor = float(np.min(self.arm_decel / self.decel))
        self.reset()

    def reset(self) -> None:
        """No reference yet, no joint held back."""
        self._last: Reference | None = None
        self.engaged = np.zeros(len(self.low), dtype=bool)
        self.stopping, self.stopped_for = False, None
        self._braking = self.decel
        # The limits as floats, for the common cycle's check (:meth:`_passes`).
        self._ref_limits = [x.tolist() for x in (self.decel, self.low, self.high)]
        self._arm_limits = [x.tolist() for x in (self.arm_decel, self.arm_low, self.arm_high)]
        self._qd_max = self.qd_max.tolist()

    def safe(self, q: np.ndarray, qd: np.ndarray, decel=None, low=None, high=None) -> np.ndarray:
        """Per joint: inside ``[low, high]`` (default: the references' limits) and able to
        stop before them at ``decel`` (default: the references')."""
        decel = self.decel if decel is None else decel
        low = self.low if low is None else low
        high = self.high if high is None else high
        stopped_at = q + qd * np.abs(qd) / (2.0 * decel)  # braking from now
        return (np.minimum(q, stopped_at) >= low) & (np.maximum(q, stopped_at) <= high)

    def shape(self, ref: Reference, q=None, qd=None) -> tuple[Reference, bool]:
        """The reference to track, and whether it differs from ``ref``; ``q``, ``qd``: the
        measured joints, checked too when given."""
        ref_passes = self._ref_passes(ref)
        if ref_passes and (q is None or _all_safe(q.tolist(), qd.tolist(), *self._arm_limits)):
            self.passed(ref)
            return ref, False
        stop = None if q is None else self._arm_stop(q, qd)
        if ref_passes and stop is None:  # the arm can stop after a closer look: it passes
            self.passed(ref)
            return ref, False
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
        if stop is not None:
            # The arm itself could not stop in time: every joint stops, from where it is.
            self.engaged[:] = True
            self._braking, self.stopping = stop, True
            last = self._clipped_start(Reference(q, qd, ref.qdd), stop)
        if not self.engaged.any():
            self._braking, self.stopping = self.decel, False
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

    def passed(self, ref: Reference) -> None:
        """``ref`` passed unchanged this cycle (by :meth:`shape`, or by a compiled cycle that
        made its test): nothing is braking, and the next cycle starts from it."""
        self._braking, self.stopping = self.decel, False
        self._last = ref

    def _passes(self, ref: Reference, q, qd) -> bool:
        """Whether the reference passes unchanged: no joint held, every speed within the
        limits, the reference and the measured arm (when given) safe at the planned
        decelerations (:meth:`safe`'s test on floats; the common cycle, without arrays)."""
        if not self._ref_passes(ref):
            return False
        return q is None or _all_safe(q.tolist(), qd.tolist(), *self._arm_limits)

    def _ref_passes(self, ref: Reference) -> bool:
        """:meth:`_passes` for the reference alone (no joint held, its speeds and stops)."""
        if True in self.engaged.tolist():
            return False
        ref_q, ref_qd = ref.q.tolist(), ref.qd.tolist()
        if not all(-m <= v <= m for v, m in zip(ref_qd, self._qd_max, strict=True)):
            return False
        return _all_safe(ref_q, ref_qd, *self._ref_limits)

    def _arm_stop(self, q, qd) -> np.ndarray | None:
        """None where the measured arm can stop inside its limits; else the deceleration
        per joint of a stop of every joint from here (:meth:`stop_deceleration`). (The
        tests of :meth:`safe`, on floats.)"""
        decel, low, high = self._arm_limits
        q_f, qd_f = np.asarray(q, dtype=float).tolist(), np.asarray(qd, dtype=float).tolist()
        at_risk = _unsafe(q_f, qd_f, decel, low, high)
        if True not in at_risk:
            return None
        here = self.stop_deceleration(q, qd, at_risk)
        unsafe = _unsafe(q_f, qd_f, here.tolist(), low, high)
        if True not in unsafe:
            return None
        if self.stopped_for is None:
            self.stopped_for = unsafe.index(True)
        return here

    def stop_deceleration(self, q: np.ndarray, qd: np.ndarray, joints=None) -> np.ndarray:
        """Per joint, the deceleration [rad/s²] of every joint braking at once from
        ``(q, q̇)``, each against its own speed: ``λ · decel`` with the largest λ ≤ 1 for
        which ``|h(q, q̇) − λ M(q) (sign(q̇) ∘ decel)| ≤ torque_fraction · τ_max`` for the
        ``joints`` that must stop (a mask; default all) in this pose and at this speed
        (``h``: gravity and the velocity terms), and at least the ``arm_decel`` guaranteed
        everywhere."""
        robot = self.robot
        push = (robot.mass_matrix(q) @ (np.sign(qd) * self.decel)).tolist()
        h = robot.inverse_dynamics(q, qd, np.zeros_like(q)).tolist()
        mask = [True] * len(push) if joints is None else np.asarray(joints, dtype=bool).tolist()
        bounds = []
        for p, h_j, budget, must_stop in zip(push, h, self._budget.tolist(), mask, strict=True):
            if not (must_stop and abs(p) > 1e-9):
                bounds.append(math.inf)
            else:
                bounds.append((budget + h_j) / p if p > 0 else (budget - h_j) / -p)
        nan = any(b != b for b in bounds)
        lowest = float(np.min(bounds)) if nan else min(bounds)  # the very NaN np.min gives
        scale = min(max(lowest, self._floor), 1.0)
        return scale * self.decel

    def _clipped_start(self, ref: Reference, decel=None) -> Reference:
        """A reference already unsafe: inside the limits, at a speed it can stop from at
        ``decel`` (default: the references')."""
        decel = self.decel if decel is None else decel
        q = np.clip(ref.q, self.low, self.high)
        room = np.where(ref.qd > 0, self.high - q, q - self.low)
        speed = np.minimum(np.abs(ref.qd), np.sqrt(2.0 * decel * np.maximum(room, 0.0)))
        speed = np.minimum(speed, self.qd_max)
        return Reference(q, np.sign(ref.qd) * speed, ref.qdd)

    def _brake(self, last: Reference) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One period of braking from the last reference, stopping inside the limits."""
        dt = self.dt_s
        qd0 = last.qd
        qd1 = np.sign(qd0) * np.maximum(np.abs(qd0) - self._braking * dt, 0.0)
        q1 = last.q + 0.5 * (qd0 + qd1) * dt
        clipped = (q1 < self.low) | (q1 > self.high)
        q1 = np.clip(q1, self.low, self.high)
        qd1 = np.where(clipped, 0.0, qd1)
        return q1, qd1, (qd1 - qd0) / dt


def _unsafe(q: list, qd: list, decel: list, low: list, high: list) -> list[bool]:
    """``~``:meth:`LimitShield.safe` per joint, on floats (True where anything is NaN)."""
    unsafe = []
    for x, v, a, lo, hi in zip(q, qd, decel, low, high, strict=True):
        stopped_at = x + v * abs(v) / (2.0 * a)
        unsafe.append(not (lo <= x <= hi and lo <= stopped_at <= hi))
    return unsafe


def _all_safe(q: list, qd: list, decel: list, low: list, high: list) -> bool:
    """:meth:`LimitShield.safe` for every joint, on floats: the same braking distance,
    operation for operation (False where anything is NaN, as there)."""
    for x, v, a, lo, hi in zip(q, qd, decel, low, high, strict=True):
        stopped_at = x + v * abs(v) / (2.0 * a)
        if not (lo <= x <= hi and lo <= stopped_at <= hi):
            return False
    return True
