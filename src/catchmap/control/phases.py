"""The phases after the catch, each a small object producing a joint reference per cycle.

``FollowThrough``: the hand goes on along the ball's line and decelerates (a time-optimal
jerk-limited profile from Ruckig, mapped to the joints by inverse kinematics), rather than
letting the elbow's centripetal motion fling the ball out of the palm. ``Brake``: a
joint-space Ruckig stop, when following is not possible or the catch was given up.
"""

from __future__ import annotations

import numpy as np

from catchmap import linalg
from catchmap.arm.robot import Robot
from catchmap.control.servo import Reference
from catchmap.errors import CatchmapError


class _VelocityStop:
    """A Ruckig profile from a current state to rest (velocity interface), stepped per cycle."""

    def __init__(self, dt_s, position, velocity, acceleration, max_v, max_a, max_j) -> None:
        import ruckig

        n = len(position)
        self._otg = ruckig.Ruckig(n, dt_s)
        self._inp = inp = ruckig.InputParameter(n)
        self._out = ruckig.OutputParameter(n)
        self._result = ruckig.Result
        inp.control_interface = ruckig.ControlInterface.Velocity
        inp.current_position = list(position)
        inp.current_velocity = list(velocity)
        inp.current_acceleration = list(acceleration)
        inp.target_velocity, inp.target_acceleration = [0.0] * n, [0.0] * n
        inp.max_velocity, inp.max_acceleration = list(max_v), list(max_a)
        inp.max_jerk = list(max_j)

    def advance(self):
        """One period: (ok, finished, position, velocity, acceleration); ok is False when
        Ruckig could not plan (the arrays are then meaningless)."""
        status = self._otg.update(self._inp, self._out)
        ok = status in (self._result.Working, self._result.Finished)
        out = self._out
        state = (np.array(out.new_position), np.array(out.new_velocity))
        acc = np.array(out.new_acceleration)
        if ok:
            out.pass_to_input(self._inp)
        return ok, status == self._result.Finished, state[0], state[1], acc, status


class FollowThrough:
    """The hand's straight-line deceleration after the catch.

    Args:
        robot: the arm. q, qd: measured joints at the catch. joints: the three joints that
        move the catch point (the others held). decel: deceleration along the line [m/s²].
        jerk: its jerk limit [m/s³]. dt_s: the control period [s].
    """

    name = "follow"

    def __init__(self, robot: Robot, q, qd, joints, decel: float, jerk: float, dt_s: float):
        self.robot, self.joints = robot, list(joints)
        self._columns = np.asarray(self.joints, dtype=np.intp)  # as the list indexes, faster
        self.p0 = robot.catch_position(q)
        v = robot.catch_jacobian(q) @ qd
        self.speed = float(np.linalg.norm(v))
        self.direction = v / self.speed if self.speed > 0 else v
        self._stop = _VelocityStop(
            dt_s, [0.0], [self.speed], [0.0], [self.speed + 1.0], [decel], [jerk]
        )
        self.q_ref = q.copy()
        self.finished = False

    def reference(self) -> Reference | None:
        """This cycle's reference, or None where the controller must brake instead (Ruckig
        failed, or the line leads near a singularity or a joint limit)."""
        ok, finished, dist, dist_d, dist_dd, _ = self._stop.advance()
        if not ok:
            return None
        robot, joints, u = self.robot, self._columns, self.direction
        q_ref = robot.solve_catch_point(self.p0 + u * dist[0], self.q_ref, joints, iterations=3)
        J = robot.catch_jacobian(q_ref).take(joints, axis=1)
        if linalg.cond(J) > 1e3 or not robot.within_joint_limits(q_ref):
            return None
        qd_ref = np.zeros(robot.nq)
        qd_ref[joints] = linalg.solve(J, u * dist_d[0])
        qdd_ref = np.zeros(robot.nq)
        qdd_ref[joints] = linalg.solve(J, u * dist_dd[0] - robot.catch_jdot_qdot(q_ref, qd_ref))
        self.q_ref, self.finished = q_ref, finished
        return Reference(q_ref, qd_ref, qdd_ref)


class Brake:
    """A joint-space time-optimal stop from the current state.

    Args:
        robot: the arm. q, qd: measured joints. qdd: the last desired acceleration [rad/s²].
        torque_fraction: share of each joint's torque limit the plan may use (over its own
        inertia; coupling and gravity take the rest). jerk: limit [rad/s³]. dt_s: period [s].
    """

    name = "brake"

    def __init__(self, robot: Robot, q, qd, qdd, torque_fraction: float, jerk: float, dt_s):
        M = robot.mass_matrix(q)
        acc = torque_fraction * robot.tau_max / np.diag(M)
        self._stop = _VelocityStop(
            dt_s,
            q,
            np.clip(qd, -robot.qd_max, robot.qd_max),
            np.clip(qdd, -acc, acc),
            robot.qd_max,
            acc,
            [jerk] * robot.nq,
        )
        self.finished = False

    def reference(self) -> Reference:
        """This cycle's reference."""
        ok, finished, q, qd, qdd, status = self._stop.advance()
        if not ok:
            raise CatchmapError(f"Ruckig could not plan the brake ({status})")
        self.finished = finished
        return Reference(q, qd, qdd)
