"""The catching controller at 1 kHz: the direct mapping, then braking with Ruckig.

``CatchController.step(time_s, ball, joints) -> Command`` is all a real-time loop calls. The
ball state comes from whatever sees the ball (the simulation's truth, or cameras and an
estimator) through :class:`BallState`; the controller does not know which.

Phases: ``wait`` (no ball yet: hold the ready pose), ``track`` (from t0, when the ball is
first available: the mapping with its start correction, computed torque plus PD),
``follow`` (from the catch, when q_c,i reaches q_alpha: the hand goes on along the ball's
line and decelerates, a time-optimal jerk-limited profile from Ruckig mapped to the joints by
inverse kinematics), ``brake`` (a joint-space Ruckig stop, when following is not possible or
the mapping failed), ``hold`` (at rest).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from catchmap.errors import CatchmapError, MappingError
from catchmap.mapping import Mapping
from catchmap.mapping_file import LearnedMapping
from catchmap.robot import HAND_OPEN, Q_READY, Robot


@dataclass(frozen=True)
class BallState:
    """What the vision side reports at one instant (world frame).

    Attributes:
        t_s: time the state refers to [s]. p: position [m], v: velocity [m/s],
        a: acceleration [m/s²], shape (3,) each. valid: False when there is no track.
    """

    t_s: float
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    valid: bool = True


@dataclass(frozen=True)
class JointState:
    """Measured arm state: q [rad], qd [rad/s], shape (4,) each."""

    q: np.ndarray
    qd: np.ndarray


@dataclass
class Command:
    """One cycle's output: arm torques [N m] (within the limits), finger targets [rad],
    the phase, and for logging the desired motion (NaN outside ``track``)."""

    tau: np.ndarray
    q_fingers: np.ndarray
    phase: str
    q_des: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))
    qd_des: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))


@dataclass(frozen=True)
class ControllerConfig:
    """Gains and hand timing.

    Attributes:
        kp: proportional gain per joint [N m/rad]. kd: derivative gain [N m s/rad].
        fingers_open: finger angles while waiting and approaching [rad], proximal and
            distal of each finger (a cup that the ball enters along the palm normal).
        fingers_closed: finger angles that cage a held ball [rad]: the proximal links lean
            in past upright and the distal ones close over it, so that the gaps between the
            three fingers are narrower than the ball.
        finger_speed: finger joint speed when closing [rad/s] (180° in 0.1 s).
        close_lead_s: extra time before the predicted catch to start closing [s], on top
            of the fingers' own closing time.
        follow_decel: deceleration of the hand along the ball's line after the catch
            [m/s²]: the hand travels on with the ball and slows it, rather than letting the
            elbow's centripetal motion fling it out of the palm.
        follow_jerk: jerk limit of that deceleration [m/s³].
        brake_torque_fraction: share of each joint's torque limit the joint-space brake (when
            the follow-through cannot be used) may plan with.
        brake_jerk: jerk limit of the joint-space brake [rad/s³].
        hand: False keeps the fingers open (an experiment without a hand).
    """

    kp: tuple[float, ...] = (2500.0, 2500.0, 900.0, 900.0)
    kd: tuple[float, ...] = (100.0, 100.0, 40.0, 40.0)
    fingers_open: tuple[float, ...] = HAND_OPEN
    fingers_closed: tuple[float, ...] = (1.9, 0.6) * 3
    finger_speed: float = np.pi / 0.1
    close_lead_s: float = 0.0
    follow_decel: float = 120.0
    follow_jerk: float = 2.0e4
    brake_torque_fraction: float = 0.8
    brake_jerk: float = 2.0e5
    hand: bool = True


class CatchController:
    """The controller: holds the state between cycles.

    Args:
        robot: the arm (its profile gives the limits).
        learned: the learned mapping (α*, structure) for this arm and profile.
        config: gains and hand timing.
        use_fast: evaluate the mapping with generated C (else the reference).
        q_ready: the waiting pose [rad].
        dt_s: the control period [s].
    """

    def __init__(
        self,
        robot: Robot,
        learned: LearnedMapping,
        config: ControllerConfig = ControllerConfig(),
        use_fast: bool = True,
        q_ready: np.ndarray = Q_READY,
        dt_s: float = 1e-3,
    ) -> None:
        learned.check_robot(robot)
        self.robot, self.learned, self.config = robot, learned, config
        self.mapping = Mapping(robot, learned.spec)
        self.q_ready = np.asarray(q_ready, dtype=float)
        self.dt_s = dt_s
        self.kp, self.kd = np.array(config.kp), np.array(config.kd)
        self.fast = None
        if use_fast:
            from catchmap.fast import FastMapping

            self.fast = FastMapping(self.mapping)
        self._closing_time = float(
            np.max(np.abs(np.subtract(config.fingers_closed, config.fingers_open)))
            / config.finger_speed
        )
        self.reset()

    def reset(self) -> None:
        """Back to waiting, before a new throw."""
        self.phase = "wait"
        self.t0_s = None
        self.t_catch_s = None
        self.catch_fraction = None
        self._s_prev = None
        self.t_close_s = None
        self.t_rest_s = None
        self.failure = ""
        self.alpha = None
        self._q_warm = None
        self._finger_target = np.array(self.config.fingers_open, dtype=float)
        self._fingers_goal = self._finger_target.copy()
        self._qdd_des = np.zeros(4)
        self._brake = None
        self._hold_q = self.q_ready.copy()

    # --- one cycle -------------------------------------------------------------------------

    def step(self, time_s: float, ball: BallState | None, joints: JointState) -> Command:
        """One control cycle: the torque to apply now and the finger targets."""
        q, qd = joints.q, joints.qd
        if self.phase == "wait" and ball is not None and ball.valid:
            self._start(time_s, ball, q, qd)
        if self.phase == "track":
            if ball is None or not ball.valid:
                # No new measurement: keep the last desired motion (a real system would
                # predict; the estimator does that before the controller sees it).
                return self._track_command(q, qd)
            command = self._track(time_s, ball, q, qd)
            if command is not None:
                return command
        if self.phase == "follow":
            command = self._following(time_s, q, qd)
            if command is not None:
                return command
        if self.phase == "brake":
            return self._braking(time_s, q, qd)
        return self._hold(q, qd)

    # --- phases ----------------------------------------------------------------------------

    def _start(self, time_s, ball, q, qd) -> None:
        try:
            state0 = self.mapping.evaluate(self.mapping.zero_alpha(), ball.p, ball.v, ball.a)
        except MappingError as exc:
            self._fail(time_s, q, qd, f"mapping: {exc}")
            return
        from catchmap.mapping import start_correction

        self.alpha = start_correction(
            self.learned.alpha, state0.phi, state0.phi_d, q - state0.q_c, qd - state0.qd_c
        )
        self._q_warm = state0.q_c[list(self.mapping.spec.mapped)]
        if self.fast is not None:
            self.fast.start(self.alpha, self._q_warm)
        self.t0_s = time_s
        self.phase = "track"

    def _track(self, time_s, ball, q, qd):
        spec = self.mapping.spec
        if self.fast is not None:
            self.fast.cycle(ball.p, ball.v, ball.a)
            if not self.fast.residual <= 1e-6:
                self._fail(time_s, q, qd, f"mapping: residual {self.fast.residual:.1e} m")
                return None
            q_d, qd_d, tau_d = self.fast.q, self.fast.qd, self.fast.tau
            self._qdd_des = self.fast.qdd.copy()
            s = self.fast.q_c[spec.elbow_slot] - spec.q_alpha
            s_dot = self.fast.qd_c[spec.elbow_slot]
        else:
            try:
                st = self.mapping.evaluate(self.alpha, ball.p, ball.v, ball.a, self._q_warm)
            except MappingError as exc:
                self._fail(time_s, q, qd, f"mapping: {exc}")
                return None
            self._q_warm = st.q_c[list(spec.mapped)]
            q_d, qd_d, tau_d, self._qdd_des = st.q, st.qd, st.tau, st.qdd
            s = self._q_warm[spec.elbow_slot] - spec.q_alpha
            s_dot = st.qd_c[spec.elbow]
        self._last = (q_d.copy(), qd_d.copy(), tau_d.copy())
        # Close the hand at the predicted catch time less the fingers' closing time.
        if self.t_close_s is None and self.config.hand and s_dot > 0:
            if -s / s_dot <= self._closing_time + self.config.close_lead_s:
                self.t_close_s = time_s
                self._fingers_goal = np.array(self.config.fingers_closed, dtype=float)
        s_prev, self._s_prev = self._s_prev, s
        if s >= 0.0:
            self.t_catch_s = time_s
            # Where in the last period s crossed 0 (1 = now), for exact catch measurements.
            self.catch_fraction = 1.0 if s_prev is None else float(-s_prev / (s - s_prev))
            self._begin_follow(q, qd)
            return None
        return self._track_command(q, qd)

    def _track_command(self, q, qd) -> Command:
        q_d, qd_d, tau_d = self._last
        tau = tau_d + self.kp * (q_d - q) + self.kd * (qd_d - qd)
        return Command(self._saturate(tau), self._fingers(), "track", q_d, qd_d)

    def _begin_follow(self, q, qd) -> None:
        import ruckig

        robot, mapped = self.robot, list(self.mapping.spec.mapped)
        p = robot.catch_position(q)
        v = robot.catch_jacobian(q) @ qd
        speed = float(np.linalg.norm(v))
        if speed < 1e-3:
            self._begin_brake(q, qd)
            return
        otg = ruckig.Ruckig(1, self.dt_s)
        inp = ruckig.InputParameter(1)
        inp.control_interface = ruckig.ControlInterface.Velocity
        inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [speed], [0.0]
        inp.target_velocity, inp.target_acceleration = [0.0], [0.0]
        inp.max_velocity = [speed + 1.0]
        inp.max_acceleration = [self.config.follow_decel]
        inp.max_jerk = [self.config.follow_jerk]
        self._follow = (otg, inp, ruckig.OutputParameter(1), ruckig.Result, p, v / speed)
        self._q_ref = q.copy()
        self._mapped = mapped
        self.phase = "follow"

    def _following(self, time_s, q, qd):
        otg, inp, out, result, p0, u = self._follow
        status = otg.update(inp, out)
        if status not in (result.Working, result.Finished):
            self._begin_brake(q, qd)
            return None
        out.pass_to_input(inp)
        s, s_d, s_dd = out.new_position[0], out.new_velocity[0], out.new_acceleration[0]
        robot, mapped = self.robot, self._mapped
        p_des = p0 + u * s
        q_ref = self._q_ref.copy()
        for _ in range(3):  # Newton on the mapped joints, warm-started from the last cycle
            J = robot.catch_jacobian(q_ref)[:, mapped]
            q_ref[mapped] += np.linalg.solve(J, p_des - robot.catch_position(q_ref))
        J = robot.catch_jacobian(q_ref)[:, mapped]
        if np.linalg.cond(J) > 1e3 or not robot.within_joint_limits(q_ref):
            self._begin_brake(q, qd)  # near a singularity or a limit: stop in joint space
            return None
        qd_ref = np.zeros(robot.nq)
        qd_ref[mapped] = np.linalg.solve(J, u * s_d)
        qdd_ref = np.zeros(robot.nq)
        qdd_ref[mapped] = np.linalg.solve(J, u * s_dd - robot.catch_jdot_qdot(q_ref, qd_ref))
        self._q_ref, self._qdd_des = q_ref, qdd_ref
        if status == result.Finished:
            self.phase, self.t_rest_s, self._hold_q = "hold", time_s, q_ref
        tau = robot.inverse_dynamics(q_ref, qd_ref, qdd_ref)
        tau += self.kp * (q_ref - q) + self.kd * (qd_ref - qd)
        return Command(self._saturate(tau), self._fingers(), "follow", q_ref, qd_ref)

    def _begin_brake(self, q, qd) -> None:
        import ruckig

        robot = self.robot
        M = robot.mass_matrix(q)
        # Plan with a share of each joint's torque over its own inertia: coupling and
        # gravity take the rest.
        acc = self.config.brake_torque_fraction * robot.tau_max / np.diag(M)
        otg = ruckig.Ruckig(robot.nq, self.dt_s)
        inp = ruckig.InputParameter(robot.nq)
        inp.control_interface = ruckig.ControlInterface.Velocity
        inp.current_position = list(q)
        inp.current_velocity = list(np.clip(qd, -robot.qd_max, robot.qd_max))
        inp.current_acceleration = list(np.clip(self._qdd_des, -acc, acc))
        inp.target_velocity = [0.0] * robot.nq
        inp.target_acceleration = [0.0] * robot.nq
        inp.max_velocity = list(robot.qd_max)
        inp.max_acceleration = list(acc)
        inp.max_jerk = [self.config.brake_jerk] * robot.nq
        self._brake = (otg, inp, ruckig.OutputParameter(robot.nq), ruckig.Result)
        self.phase = "brake"

    def _braking(self, time_s, q, qd) -> Command:
        otg, inp, out, result = self._brake
        status = otg.update(inp, out)
        if status not in (result.Working, result.Finished):
            raise CatchmapError(f"Ruckig could not plan the brake ({status})")
        q_r, qd_r, qdd_r = (
            np.array(x) for x in (out.new_position, out.new_velocity, out.new_acceleration)
        )
        out.pass_to_input(inp)
        if status == result.Finished:
            self.phase, self.t_rest_s = "hold", time_s
            self._hold_q = q_r
        tau = self.robot.inverse_dynamics(q_r, qd_r, qdd_r)
        tau += self.kp * (q_r - q) + self.kd * (qd_r - qd)
        return Command(self._saturate(tau), self._fingers(), "brake", q_r, qd_r)

    def _hold(self, q, qd) -> Command:
        tau = self.robot.gravity(q) + self.kp * (self._hold_q - q) - self.kd * qd
        return Command(
            self._saturate(tau), self._fingers(), self.phase, self._hold_q.copy(), np.zeros(4)
        )

    def _fail(self, time_s, q, qd, why: str) -> None:
        self.failure = why
        self._qdd_des = np.zeros(4)
        self._begin_brake(q, qd)
        self.phase = "brake"

    # --- helpers ---------------------------------------------------------------------------

    def _fingers(self) -> np.ndarray:
        step = self.config.finger_speed * self.dt_s
        self._finger_target += np.clip(self._fingers_goal - self._finger_target, -step, step)
        return self._finger_target.copy()

    def _saturate(self, tau: np.ndarray) -> np.ndarray:
        return np.clip(tau, -self.robot.tau_max, self.robot.tau_max)


__all__ = [
    "BallState",
    "CatchController",
    "Command",
    "ControllerConfig",
    "JointState",
]
