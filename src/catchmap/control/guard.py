"""What makes a controller safe to put on a real arm, whatever it is given.

:class:`Guard` wraps any :class:`catchmap.control.types.Controller`: inputs that are not
finite or not physical are not passed on (a ball state with NaN, inf or absurd values is
no measurement; a time that is not finite or goes backwards is replaced by the last time
plus one period); a joint state that is not finite or cannot be read (a sensor that
raises), or an exception from the controller, latches a documented safe behaviour for the
rest of the throw (gravity compensation with joint damping at the measured pose, or at the
last valid one); and every command leaves finite, within the torque limits, with finite
finger targets within their range. So ``step()`` never raises and never commands NaN.
"""

from __future__ import annotations

import math

import numpy as np

from catchmap.control.types import BallState, Command, JointState

# Beyond these the inputs are not a ball in flight or an arm: [m], [m/s], [m/s²].
MAX_BALL_POSITION_M = 50.0
MAX_BALL_SPEED_MPS = 100.0
MAX_BALL_ACCEL_MPS2 = 1000.0
# A joint angle or speed beyond these is a sensor fault: [rad], [rad/s].
MAX_JOINT_ANGLE_RAD = 2 * np.pi
MAX_JOINT_SPEED_RAD_S = 200.0
_FLOAT = np.dtype(float)


def _bounded(x, n: int, bound: float) -> np.ndarray | None:
    """``x`` as ``n`` floats if every ``|x_i| <= bound`` (so every one finite), else None."""
    if type(x) is np.ndarray and x.dtype == _FLOAT and x.shape == (n,):
        values = x  # what np.asarray(x, dtype=float).reshape(n) would give, without its cost
    else:
        try:
            values = np.asarray(x, dtype=float).reshape(n)
        except Exception:  # not n floats (an int beyond a float overflows)
            return None
    return values if _within(values.tolist(), bound) else None


def _within(values: list, bound: float) -> bool:
    """Whether every float is finite and within ``±bound`` (False for NaN)."""
    return all(map(math.isfinite, values)) and -bound <= min(values) and max(values) <= bound


def _finite(x: np.ndarray) -> bool:
    """Whether every element is finite (``np.isfinite(x).all()`` for a small array)."""
    return all(map(math.isfinite, x.ravel().tolist()))


def sane_ball(ball: BallState | None) -> BallState | None:
    """The ball state if it is a valid, finite, physical measurement, else None."""
    try:
        if ball is None or not getattr(ball, "valid", False):
            return None
    except Exception:  # a validity that cannot be read
        return None
    try:
        t = float(ball.t_s)
        p = _bounded(ball.p, 3, MAX_BALL_POSITION_M)
        v = _bounded(ball.v, 3, MAX_BALL_SPEED_MPS)
        a = _bounded(ball.a, 3, MAX_BALL_ACCEL_MPS2)
    except Exception:  # fields that cannot be read as floats (overflow, a failing sensor)
        return None
    if p is None or v is None or a is None or not math.isfinite(t):
        return None
    same = p is ball.p and v is ball.v and a is ball.a and t is ball.t_s
    if same and type(ball) is BallState and ball.valid is True:
        return ball  # already what it would be rebuilt as
    return BallState(t, p, v, a, True)


def sane_joints(joints: JointState, nq: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(q, qd) if the joint state is finite and physical, else None (a sensor that raises
    anything when read, or gives what is not ``nq`` floats, is a fault as NaN is)."""
    try:
        q = _bounded(joints.q, nq, MAX_JOINT_ANGLE_RAD)
        qd = _bounded(joints.qd, nq, MAX_JOINT_SPEED_RAD_S)
    except Exception:  # a failing joint sensor: no measurement
        return None
    return None if q is None or qd is None else (q, qd)


class Guard:
    """A controller made safe by construction (see the module's docstring).

    Args:
        controller: the controller to guard (``reset()``, ``step()``).
        robot: the arm: its limits, its gravity torque.
        kd: joint damping of the safe behaviour [N m s/rad], shape (m,).
        finger_range: (low, high) of the finger targets [rad], shape (6,) each.
        q_safe: the pose assumed before any valid joint state [rad].
        fingers_safe: the finger targets before any command [rad], shape (6,).
        dt_s: the control period [s].
    """

    def __init__(
        self, controller, robot, kd, finger_range, q_safe, fingers_safe, dt_s: float = 1e-3
    ):
        self.controller, self.robot, self.dt_s = controller, robot, dt_s
        self.fingers_safe = np.asarray(fingers_safe, dtype=float)
        self.kd = np.asarray(kd, dtype=float)
        self.finger_low, self.finger_high = (np.asarray(x, dtype=float) for x in finger_range)
        self.q_safe = np.asarray(q_safe, dtype=float)
        self._tau_low = -robot.tau_max
        self.reset()

    def reset(self) -> None:
        self.controller.reset()
        self.fault = ""
        self._t_last = None
        self._q_last = self.q_safe.copy()
        self._command_last: Command | None = None

    def step(self, time_s, ball, joints) -> Command:
        t = self._time(time_s)
        measured = sane_joints(joints, self.robot.nq)
        if measured is None:
            self.fault = self.fault or "joint state not finite or not physical"
            return self._safe(t, self._q_last, np.zeros(self.robot.nq))
        q, qd = measured
        self._q_last = q
        if self.fault:
            return self._safe(t, q, qd)
        try:
            if not (type(joints) is JointState and q is joints.q and qd is joints.qd):
                joints = JointState(q, qd)
            command = self.controller.step(t, sane_ball(ball), joints)
            command = self._checked(command)
        except Exception as exc:  # the control loop must go on, safely
            self.fault = f"controller raised {type(exc).__name__}: {exc}"
            return self._safe(t, q, qd)
        self._command_last = command
        return command

    def faulted(self, time_s, q: np.ndarray, qd: np.ndarray, exc: Exception) -> Command:
        """The fault :meth:`step` latches when the controller raises, for a cycle its caller
        ran itself (a compiled cycle that raised after it had changed the controller): the
        safe behaviour at the measured (q, qd), which :meth:`step`'s checks accepted."""
        t = self._time(time_s)
        self._q_last = q
        self.fault = f"controller raised {type(exc).__name__}: {exc}"
        return self._safe(t, q, qd)

    def passed(self, time_s, q: np.ndarray, command: Command) -> None:
        """A cycle its caller ran itself after making :meth:`step`'s checks (a compiled
        cycle): the clock, the last valid pose and the last command move on as
        :meth:`step` moves them."""
        self._time(time_s)
        self._q_last = q
        self._command_last = command

    def _time(self, time_s) -> float:
        try:
            t = float(time_s)
        except Exception:  # not a number, or beyond a float (OverflowError)
            t = float("nan")
        if self._t_last is not None and not (math.isfinite(t) and t > self._t_last):
            t = self._t_last + self.dt_s
        elif self._t_last is None and not math.isfinite(t):
            t = 0.0
        self._t_last = t
        return t

    def _checked(self, command: Command) -> Command:
        """The command, or an exception if it is not finite (the guard then takes over)."""
        tau = np.asarray(command.tau, dtype=float).reshape(self.robot.nq)
        fingers = np.asarray(command.q_fingers, dtype=float).reshape(self.finger_low.shape)
        if not (_finite(tau) and _finite(fingers)):
            raise FloatingPointError("the command is not finite")
        # Copies: the command outlives the controller's buffers.
        q_des = np.array(command.q_des, dtype=float)
        qd_des = np.array(command.qd_des, dtype=float)
        if not (_finite(q_des) and _finite(qd_des)):
            q_des, qd_des = np.nan_to_num(q_des), np.nan_to_num(qd_des)
        tau_max = self.robot.tau_max
        return Command(
            np.minimum(np.maximum(tau, self._tau_low), tau_max),
            np.minimum(np.maximum(fingers, self.finger_low), self.finger_high),
            command.phase,
            q_des,
            qd_des,
            command.started,
            command.catch_fraction,
            command.failure,
        )

    def _safe(self, t: float, q: np.ndarray, qd: np.ndarray) -> Command:
        """Gravity compensation and joint damping at q: the arm slows to rest where it is."""
        tau = np.nan_to_num(self.robot.gravity(q)) - self.kd * qd
        tau = np.clip(np.nan_to_num(tau), -self.robot.tau_max, self.robot.tau_max)
        last = self._command_last
        fingers = last.q_fingers if last is not None else self.fingers_safe
        return Command(
            tau,
            np.clip(fingers, self.finger_low, self.finger_high),
            "fault",
            np.clip(q, self.robot.q_min, self.robot.q_max),
            np.zeros(self.robot.nq),
            failure=self.fault,
        )
