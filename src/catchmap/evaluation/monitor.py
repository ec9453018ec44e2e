"""What is measured at every step of a throw, and how the throw is judged.

The monitor is the judge, not a sensor: it reads the simulation's truth (contacts, the
ball's true state) and the controller's commands, never anything the controller could use.
"""

from __future__ import annotations

import numpy as np

from catchmap.arm.robot import HAND_OPEN, Robot
from catchmap.control.types import BallState, Command

HOLD_AFTER_REST_S = 0.5
# The order in which a miss is explained: the first that applies.
MISS_REASONS = (
    "infeasible",  # the catch needs more joint speed than the limits, for any mapping
    "mapping",  # the controller gave up (its mapping failed)
    "hit before the catch",  # the ball struck the arm or pedestal before the hand
    "missed",  # the ball never touched the hand
    "dropped from the hand",  # held, closed and at rest, but not held to the end
    "bounced off",  # touched the hand and was not kept
)


class Monitor:
    """Per-step measurements of one throw.

    Args:
        sim: the simulation (truth). robot: the arm's limits.
        estimate_errors: whether to measure the controller's ball estimate against the
            truth (not with ideal vision, where it is the truth).
    """

    def __init__(self, sim, robot: Robot, estimate_errors: bool) -> None:
        self.sim, self.robot, self.estimate_errors = sim, robot, estimate_errors
        nan = float("nan")
        self.peak_tau = np.zeros(robot.nq)
        self.peak_qd = np.zeros(robot.nq)
        self.margin = np.inf
        self.tracking, self.cost_terms = 0.0, []
        self.touched_hand = self.touched_other_first = False
        self.pos_err = self.rel_speed = self.contact_speed = nan
        self.est_pos_err = self.est_vel_err = nan
        self._est_now = (nan, nan)
        self._rel_prev = self._rel_now = None
        self.t0_s = self.t_catch_s = self.t_rest_s = None
        self.closed = False
        self.failure = ""

    def before_step(self, ball: BallState) -> None:
        """The hand-ball state before this step, and the estimate's error of this cycle."""
        sim = self.sim
        if np.isnan(self.pos_err):
            catch = sim.index.catch_body
            self._rel_prev, self._rel_now = (
                self._rel_now,
                (
                    sim.data.xpos[catch] - sim.ball_position(),
                    sim.body_velocity(catch) - sim.ball_velocity(),
                ),
            )
        if self.estimate_errors and ball.valid:
            self._est_now = (
                float(np.linalg.norm(ball.p - sim.ball_position())),
                float(np.linalg.norm(ball.v - sim.ball_velocity())),
            )

    def after_step(self, t: float, command: Command, q: np.ndarray, qd: np.ndarray) -> None:
        """What this cycle's command and the step it drove changed (q, qd: the joints the
        controller saw)."""
        robot, tau = self.robot, command.tau
        self.peak_tau = np.maximum(self.peak_tau, np.abs(tau) / robot.tau_max)
        self.peak_qd = np.maximum(self.peak_qd, np.abs(qd) / robot.qd_max)
        self.margin = min(
            self.margin, float(np.min(q - robot.q_min)), float(np.min(robot.q_max - q))
        )
        self._events(t, command)
        if command.phase == "track":
            self.tracking = max(self.tracking, float(np.max(np.abs(command.q_des - q))))
            self.cost_terms.append(np.sum((tau / robot.tau_max) ** 2 + (qd / robot.qd_max) ** 2))
        if command.catch_fraction is not None and np.isnan(self.pos_err):
            self._at_catch(command.catch_fraction)
        self._contacts()

    def _events(self, t: float, command: Command) -> None:
        if self.t0_s is None and command.started:
            self.t0_s = t
        if self.t_rest_s is None and command.phase == "hold":
            self.t_rest_s = t
        if command.catch_fraction is not None and self.t_catch_s is None:
            self.t_catch_s = t
        # Closing was commanded: a finger target left the open hand the throw started with.
        self.closed |= not np.array_equal(command.q_fingers, HAND_OPEN)
        self.failure = self.failure or command.failure

    def _at_catch(self, fraction: float) -> None:
        """Hand minus ball at the crossing, interpolated within the control period: the
        controller saw the crossing at this cycle, from the state before this step."""
        if self.estimate_errors:
            self.est_pos_err, self.est_vel_err = self._est_now
        prev, now = self._rel_prev, self._rel_now
        u = fraction if prev is not None else 1.0
        before = prev if prev is not None else now
        self.pos_err = float(np.linalg.norm(before[0] + u * (now[0] - before[0])))
        self.rel_speed = float(np.linalg.norm(before[1] + u * (now[1] - before[1])))

    def _contacts(self) -> None:
        sim, index = self.sim, self.sim.index
        for other in sim.ball_contacts():
            if int(sim.model.geom_bodyid[other]) in index.hand_bodies:
                if not self.touched_hand:
                    self.contact_speed = float(
                        np.linalg.norm(sim.body_velocity(index.catch_body) - sim.ball_velocity())
                    )
                self.touched_hand = True
            elif other != index.floor_geom and not self.touched_hand:
                self.touched_other_first = True

    def done(self, t: float) -> bool:
        """Whether the throw is over: held long enough after rest, or the ball on the floor."""
        if self.t_rest_s is not None and t > self.t_rest_s + HOLD_AFTER_REST_S:
            return True
        ball_p, ball_v = self.sim.ball_position(), self.sim.ball_velocity()
        return bool(ball_p[2] < self.sim.ball.radius + 0.005 and ball_v[2] > -0.1)

    def held(self) -> bool:
        """The ball touches the hand, near the catch point, and not the floor."""
        sim, index = self.sim, self.sim.index
        touching = sim.ball_contacts()
        on_floor = index.floor_geom in touching
        on_hand = any(int(sim.model.geom_bodyid[g]) in index.hand_bodies for g in touching)
        near = np.linalg.norm(sim.data.xpos[index.catch_body] - sim.ball_position()) < 0.12
        return bool(on_hand and near and not on_floor)

    def rested(self) -> bool:
        """The arm came to rest and the run lasted the holding time after it."""
        return (
            self.t_rest_s is not None
            and self.sim.data.time >= self.t_rest_s + HOLD_AFTER_REST_S - 2 * self.sim.dt_s
        )

    def judge(self, catch_speed_ratio: float) -> tuple[bool, str]:
        """(success, reason): caught when the hand closed, the ball is held and the arm
        rested; otherwise the first of :data:`MISS_REASONS` that applies."""
        rested = self.rested()
        if self.held() and self.closed and rested:
            return True, ""
        applies = {
            "infeasible": catch_speed_ratio > 1.0,
            "mapping": bool(self.failure),
            "hit before the catch": self.touched_other_first,
            "missed": not self.touched_hand,
            "dropped from the hand": self.closed and self.t_rest_s is not None,
        }
        return False, next((r for r in MISS_REASONS[:-1] if applies[r]), MISS_REASONS[-1])
