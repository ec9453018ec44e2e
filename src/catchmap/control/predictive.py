"""Predict-then-plan catching: the classical rival of the direct mapping (issue 10).

From the ball state the controller is given, the flight is predicted with the estimator's
own model (the core's ``first_entry``: gravity and quadratic drag of the nominal ball) to
where it crosses the *same* catching surface as the direct mapping's (the elbow at
``q_alpha``: with the shoulder's axes crossing, a sphere about the shoulder). There the
catch state is inverse kinematics, ``q* = l_c⁻¹(r*)`` and ``q̇* = J_c⁻¹ v*``: the hand
velocity-matched to the ball, as the direct mapping's catch is. A time-optimal,
jerk-limited joint trajectory (Ruckig, with that target velocity and the predicted time as
its minimum duration) takes the arm there; where the time is too short it arrives as soon
as it can (the best reachable state). Joint speeds are limited to ``q̇_max``; accelerations
to the least share of ``τ_max / M_ii`` (at the start pose) with which the plan arrives on
time, one step more for margin (:data:`EFFORTS`): Ruckig's profiles accelerate at their
limits, and the torque they leave is what coupling, gravity and tracking need.

:class:`PredictiveController` re-plans every ``replan_s`` (default: every cycle) as the
prediction changes, from the measured joints: the arm's tracking error is folded into the
new plan rather than fought by the servo (re-planning from the reference instead caught 35
of 40 paper throws, against 39). A new plan replaces the old only where it still arrives in
time. ``once=True`` plans once and never revises it, the open-loop interceptor: on the
first ball it is given (the track confirmed) whose predicted flight reaches the surface
*and* whose predicted crossing has settled (within ``SETTLE_M`` of the one predicted
``SETTLE_S`` before), or sooner where it can wait no longer (only its highest effort still
arrives on time). Planned on the first confirmed ball, as it was, it spent its one plan
on the estimate's roughest velocity.
Everything else is the direct controller's, settings included (one
:class:`ControllerConfig` for every controller): the limit shield, computed-torque
tracking, the hand closing on the predicted catch time with the same lead, the on-palm
catch, the catch declared when the ball crosses the catching surface, the follow-through
and the brake, the guard. (Until issue 28 the rivals had no closing lead and no on-palm
catch; given the direct controller's hand, ``predictive`` went from 17 to 20 of 20 paper
throws.)
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from catchmap import _core
from catchmap.arm.robot import Q_READY, Robot
from catchmap.ball.flight import ball_model
from catchmap.ball.params import DEFAULT_BALL, BallParams
from catchmap.control.direct import CatchController, ControllerConfig, _not_copyable
from catchmap.errors import InvalidParameter, MappingError
from catchmap.mapping.learned import LearnedMapping

# How far ahead a flight is predicted [s], and the prediction's RK4 step [s].
HORIZON_S = 1.5
PREDICT_STEP_S = 2e-3
# Shares of the torque-limited accelerations (τ_max / M_ii at the start pose) a plan tries,
# least first: Ruckig's profiles accelerate at their limits, so the least that arrives in
# time leaves the most torque for coupling, gravity and tracking.
EFFORTS = (0.3, 0.45, 0.6, 0.75, 0.9)
# After the planned arrival, how long the arm moves on at the catch velocity waiting for
# the ball to cross the surface before the catch is given up [s].
OVERRUN_S = 0.05
# predict-once commits to its one plan when the crossing it predicts has settled: within
# SETTLE_M of the one it predicted SETTLE_S earlier [m], [s] (or when it can wait no
# longer, see _start).
SETTLE_M = 0.01
SETTLE_S = 0.01


class Crossing(NamedTuple):
    """Where and when a predicted flight enters the catching surface: t_s [s] (absolute),
    p [m], v [m/s], shape (3,) each."""

    t_s: float
    p: np.ndarray
    v: np.ndarray


def predict_crossing(
    t_s: float,
    p: np.ndarray,
    v: np.ndarray,
    center: np.ndarray,
    radius: float,
    ball: BallParams = DEFAULT_BALL,
    horizon_s: float = HORIZON_S,
    step_s: float = PREDICT_STEP_S,
) -> Crossing | None:
    """The first entry of the flight from ``(p, v)`` at ``t_s`` into the sphere of
    ``radius`` about ``center``: the core's ``first_entry`` (RK4 in steps of ``step_s``
    under the ball's model, bisection on the step's cubic Hermite curve); None where it
    does not enter within ``horizon_s`` (or starts inside, or falls below the floor first)."""
    out = np.empty(7)
    model = _model_of(ball)
    found = _core.first_entry(
        model, _vector(p), _vector(v), _vector(center), float(radius),
        min(int(horizon_s / step_s), 2**31 - 1), float(step_s), out,
    )  # fmt: skip
    return Crossing(t_s + out[0], out[1:4].copy(), out[4:7].copy()) if found else None


def _model_of(ball: BallParams) -> np.ndarray:
    """The ball's core model as an array, made once per ball (a ball that cannot be
    hashed, e.g. its spin a list: made each time)."""
    try:
        return _cached_model(ball)
    except TypeError:
        return np.array(ball_model(ball))


@functools.lru_cache(maxsize=32)
def _cached_model(ball: BallParams) -> np.ndarray:
    model = np.array(ball_model(ball))
    model.flags.writeable = False
    return model


def _vector(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=float).reshape(3)


class PredictiveController(CatchController):
    """Predict-then-plan (see the module's docstring); a :class:`Controller`.

    Args:
        robot, learned, config, q_ready, dt_s: as :class:`CatchController` (``learned``
            gives the catching surface only: its α is not used).
        once: plan once, on the first ball whose flight is predicted to reach the surface,
            and never revise it (``predict-once``).
        replan_s: re-plan at most this often while tracking [s] (0: every cycle).
        ball: the ball model the flight is predicted with.
    """

    def __init__(
        self,
        robot: Robot,
        learned: LearnedMapping,
        config: ControllerConfig | None = None,
        once: bool = False,
        replan_s: float = 0.0,
        ball: BallParams = DEFAULT_BALL,
        q_ready: np.ndarray = Q_READY,
        dt_s: float = 1e-3,
    ) -> None:
        if not (math.isfinite(replan_s) and replan_s >= 0.0):
            raise InvalidParameter(f"replan_s must be a finite time >= 0 s, got {replan_s}")
        config = config or ControllerConfig()
        super().__init__(robot, learned, config, use_fast=False, q_ready=q_ready, dt_s=dt_s)
        near = self.mapping.near_side
        if not near.available:
            raise InvalidParameter(
                "the predictive controller needs the shoulder's axes to cross (a spherical "
                "catching surface); this arm's mapping has none"
            )
        self.center, self.radius = near.o.copy(), float(np.linalg.norm(near.p0))
        self.once, self.replan_s, self.ball = once, replan_s, ball
        self._limits = (list(robot.qd_max), [config.brake_jerk] * robot.nq)
        self.efforts = EFFORTS

    def __getstate__(self) -> dict:
        """As :class:`CatchController`'s, less the Ruckig objects a plan is made with
        (built again for the next plan).

        Raises:
            TypeError: a plan (a Ruckig trajectory) is under way.
        """
        state = super().__getstate__()
        if self._trajectory is not None:
            raise _not_copyable(self, "its plan")
        for name in ("_otg", "_inp", "_new_trajectory", "_ok"):
            state.pop(name, None)
        return state

    def reset(self) -> None:
        """Back to waiting, before a new throw."""
        super().reset()
        self.crossing: Crossing | None = None
        self.replans = 0
        self.effort = 0.0
        self._trajectory = None
        self._t_start = 0.0
        self._t_plan = -math.inf
        self._needed = None  # the least effort of the last plan, before any margin
        self._predicted: list[tuple[float, np.ndarray]] = []  # predict-once: (t, crossing)

    # --- the plan ----------------------------------------------------------------------

    def _start(self, time_s, ball, q, qd) -> None:
        import ruckig

        n = self.robot.nq
        self._otg = ruckig.Ruckig(n)
        self._inp = inp = ruckig.InputParameter(n)
        self._new_trajectory = lambda: ruckig.Trajectory(n)
        self._ok = (ruckig.Result.Working, ruckig.Result.Finished)
        inp.max_velocity, inp.max_jerk = self._limits
        # Accelerations from the torque limits in the pose the motion starts from.
        self._acc_full = self.robot.tau_max / np.diag(self.robot.mass_matrix(q))
        inp.target_acceleration = [0.0] * n
        settled = not self.once or self._settled(time_s, ball)
        if not self._plan(time_s, ball, (*self._measured(q, qd), np.zeros(n))):
            # No crossing predicted from this estimate (an early one can miss the surface
            # by its velocity's error): wait, and predict again from the next.
            return
        if not settled and self._needed is not None and self._needed < self.efforts[-1]:
            # Its one plan, on a prediction still moving, while it can still wait: a plan
            # below its highest effort arrives on time.
            self._trajectory, self.crossing, self.replans, self.effort = None, None, 0, 0.0
            return
        self.t0_s = self._t_ball = time_s
        self.phase = "track"

    def _settled(self, time_s: float, ball) -> bool:
        """predict-once: whether the crossing predicted now is within ``SETTLE_M`` of the
        latest one predicted at least ``SETTLE_S`` before."""
        crossing = predict_crossing(ball.t_s, ball.p, ball.v, self.center, self.radius, self.ball)
        if crossing is None:
            self._predicted.clear()
            return False
        earlier = [p for t, p in self._predicted if t <= time_s - SETTLE_S + 1e-9]
        self._predicted.append((time_s, crossing.p))
        del self._predicted[: max(0, len(self._predicted) - 64)]
        return bool(earlier) and float(np.linalg.norm(crossing.p - earlier[-1])) <= SETTLE_M

    def _plan(self, time_s, ball, state) -> bool:
        """Predict the crossing from ``ball`` and plan from ``state`` (q, q̇, q̈) to it.

        The new trajectory replaces the old one only where it arrives by the predicted
        time (or, the old plan already late, no later than it): a prediction that moved
        where the arm can no longer get in time leaves the plan as it was (so does one
        that does not reach the surface). Returns whether a plan stands.
        """
        self._t_plan = time_s
        crossing = predict_crossing(ball.t_s, ball.p, ball.v, self.center, self.radius, self.ball)
        if crossing is None or crossing.t_s <= time_s:
            return self._trajectory is not None
        target = self._catch_state(crossing)
        if target is None:
            return self._trajectory is not None
        inp = self._inp
        inp.current_position, inp.current_velocity, inp.current_acceleration = (
            list(x) for x in state
        )
        inp.target_position, inp.target_velocity = list(target[0]), list(target[1])
        inp.minimum_duration = crossing.t_s - time_s
        # On time, or (a plan already late) no later than the plan it replaces.
        due = crossing.t_s
        if self._trajectory is not None:
            due = max(due, self._t_start + self._trajectory.duration)
        # The least effort that arrives on time: the lowest torque share of the
        # accelerations that does (Ruckig's profiles accelerate at their limits).
        for fraction in [e for e in self.efforts if e >= self.effort]:
            inp.max_acceleration = list(fraction * self._acc_full)
            trajectory, status = self._calculate(inp)
            on_time = time_s + trajectory.duration <= due + self.dt_s
            if status in self._ok and on_time:
                break
        if status in self._ok and (on_time or self._trajectory is None):
            self._trajectory, self._t_start, self.crossing = trajectory, time_s, crossing
            self._needed = fraction if on_time else None
            if self.replans == 0:
                # Margin for the prediction to move: one level above the least.
                higher = [e for e in self.efforts if e > fraction]
                fraction = higher[0] if higher else fraction
            self.replans += 1
            self.effort = fraction
        return True

    def _measured(self, q, qd):
        """The measured joints as a plan's start: inside the limits."""
        return (
            np.clip(q, self.shield.low, self.shield.high),
            np.clip(qd, -self.robot.qd_max, self.robot.qd_max),
        )

    def _calculate(self, inp):
        """Ruckig's trajectory for ``inp`` and its status; a failed one (Ruckig raises on
        some inputs, e.g. a joint a hair's breadth from its target; its Python binding
        raises ValueError for a status code its enum lacks, -101, found by fuzzing) is
        retried once with the state rounded to 1e-6, then has status None."""
        import ruckig

        failed = (ruckig.RuckigError, ValueError)
        trajectory = self._new_trajectory()
        try:
            return trajectory, self._otg.calculate(inp, trajectory)
        except failed:
            pass
        for name in ("current_position", "current_velocity", "current_acceleration"):
            setattr(inp, name, [round(x, 6) for x in getattr(inp, name)])
        try:
            return trajectory, self._otg.calculate(inp, trajectory)
        except failed:
            return trajectory, None

    def _catch_state(self, crossing: Crossing):
        """(q*, q̇*) of a catch at ``crossing``, inside the limits; None where l_c⁻¹ fails."""
        try:
            q_map, _ = self.mapping.solve(crossing.p)
            qd_map = np.linalg.solve(self.mapping.kin.jacobian(q_map), crossing.v)
        except (MappingError, np.linalg.LinAlgError):
            return None
        q_target = np.clip(self.mapping.full(q_map), self.shield.low, self.shield.high)
        qd_target = self.mapping.full(qd_map, nominal=False)
        return q_target, np.clip(qd_target, -self.robot.qd_max, self.robot.qd_max)

    def _step(self, time_s, ball, q, qd):
        if self.phase == "track" and (ball is None or not ball.valid):
            # No new ball this cycle: the plan is a function of time, so the arm goes on
            # along it (the direct mapping keeps its last reference instead).
            q_d, qd_d, qdd_d = ref = self._sample(time_s)
            self._qdd_des = qdd_d
            self._last = (q_d, qd_d, self.robot.inverse_dynamics(*ref))
        return super()._step(time_s, ball, q, qd)

    def _mapping_cycle(self, time_s, ball, q, qd):
        """This cycle's reference on the plan (re-planned when due): (q_d, q̇_d, τ_d, s,
        time to the predicted catch), or None where it failed."""
        if not self.once and time_s - self._t_plan >= self.replan_s - 1e-12:
            # From where the arm is (its tracking error corrected by the new plan, not
            # fought by the servo), at the plan's acceleration.
            state = (*self._measured(q, qd), self._sample(time_s)[2])
            self._plan(time_s, ball, state)
        q_d, qd_d, qdd_d = ref = self._sample(time_s)
        if time_s - self._t_start > self._trajectory.duration + OVERRUN_S:
            self._fail(q, qd, "predicted: the arm reached the catch, the ball did not come")
            return None
        self._qdd_des = qdd_d
        try:
            s = self.mapping.s(self.mapping.solve(ball.p)[0])
        except MappingError:
            s = -math.inf  # the ball is nearer the shoulder than the surface: not caught
        tau_d = self.robot.inverse_dynamics(*ref)
        return q_d, qd_d, tau_d, s, self.crossing.t_s - time_s

    def _sample(self, time_s):
        """The plan at ``time_s``: (q, q̇, q̈); past its end, on at the catch velocity."""
        trajectory, t = self._trajectory, time_s - self._t_start
        if t <= trajectory.duration:
            return tuple(np.array(x) for x in trajectory.at_time(t)[:3])
        q, qd, _ = (np.array(x) for x in trajectory.at_time(trajectory.duration)[:3])
        q = np.clip(q + qd * (t - trajectory.duration), self.shield.low, self.shield.high)
        return q, qd, np.zeros(self.robot.nq)
