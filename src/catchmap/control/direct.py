"""The direct-mapping catching controller at 1 kHz (the paper's method).

``CatchController.step(time_s, ball, joints) -> Command`` is all a real-time loop calls
(the :class:`catchmap.control.types.Controller` protocol). The ball state comes from
whatever sees the ball (the simulation's truth, or cameras and an estimator); the controller
does not know which.

Every reference passes :class:`catchmap.control.limits.LimitShield` on its way to the
servo: it never leaves the joint limits and keeps the distance it needs to stop.

Phases: ``wait`` (no ball yet: hold the ready pose), ``track`` (from t0, when the ball is
first available: the mapping with its start correction), ``follow`` (from the catch, when
q_c,i reaches q_alpha: :class:`catchmap.control.phases.FollowThrough`), ``brake``
(:class:`catchmap.control.phases.Brake`, when following is not possible or the mapping
failed), ``hold`` (at rest). Every phase's reference is tracked by one computed-torque +
PD law saturated at the limits (:class:`catchmap.control.servo.Servo`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from catchmap.arm.robot import HAND_OPEN, Q_READY, Robot
from catchmap.control.compiled import compiled_cycles
from catchmap.control.guard import Guard
from catchmap.control.hand import Hand
from catchmap.control.limits import LimitShield, braking_deceleration, coupled_deceleration
from catchmap.control.phases import Brake, FollowThrough
from catchmap.control.servo import Reference, Servo
from catchmap.control.types import BallState, Command, JointState
from catchmap.errors import InvalidParameter, MappingError
from catchmap.mapping.learned import LearnedMapping
from catchmap.mapping.mapping import Mapping
from catchmap.mapping.start import start_correction

# A mapping cycle whose l_c(q_c) misses the ball by more than this has failed [m].
MAX_MAPPING_RESIDUAL_M = 1e-6
# One cycle's output inside the controller: (τ, finger targets, q_d, q̇_d); the guard's
# Command adds the phase and the events.
_Output = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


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
            of the fingers' own closing time. The time to the catch is ``−s/ṡ``, a linear
            extrapolation of s, which rises ever faster as the elbow swings in: it comes
            out a few ms long, and fingers that close late leave the ball loose in the palm
            (dropped from a palm-down hand once the arm rests). 15 ms is the middle of the
            range that caught best on held-out throws (10–20 ms; from 25 ms the fingers
            close before the ball is in): see docs/catching.md, "A later hand".
        follow_decel: deceleration of the hand along the ball's line after the catch
            [m/s²]: the hand travels on with the ball and slows it, rather than letting the
            elbow's centripetal motion fling it out of the palm.
        follow_jerk: jerk limit of that deceleration [m/s³].
        brake_torque_fraction: share of each joint's torque limit the joint-space brake (when
            the follow-through cannot be used) may plan with.
        brake_jerk: jerk limit of the joint-space brake [rad/s³].
        hand: False keeps the fingers open (an experiment without a hand).
        lost_ball_s: while tracking, a ball unseen (no valid state) this long makes the
            controller brake and give up the catch [s].
        decline_ratio: a mapping whose feed-forward torque asks more than this multiple of
            a joint's torque limit (a start correction too large for the arm: the ball first
            seen too close to the catching surface) is declined: the arm brakes, and the
            failure says ``declined`` (learning excludes such throws by the same measure).
        on_palm_m: a ball seen on the palm before the catching surface (no farther out of
            the palm than the catch frame holds it, and within this of the palm's axis)
            is caught there: the hand closes and the follow-through begins [m]. A steep or
            slow flight can meet the palm before the elbow reaches q_α; tracking on would
            let the ball hop off the open hand. 0 disables it.
        learned_speed_margin: α* is a polynomial fitted over the flights it was learned
            from; a flight whose ball speed at the motion start lies outside their range
            (``LearnedMapping.start_speeds``) widened by this fraction at each end is
            tracked with α = 0, the mapping without learned terms, rather than with α*
            extrapolated (slow lobs: the learned terms asked more than 3x a torque limit
            mid-flight). ``inf``: α* for every flight, as a mapping file without the range.
    """

    kp: tuple[float, ...] = (2500.0, 2500.0, 900.0, 900.0)
    kd: tuple[float, ...] = (100.0, 100.0, 40.0, 40.0)
    fingers_open: tuple[float, ...] = HAND_OPEN
    fingers_closed: tuple[float, ...] = (1.9, 0.6) * 3
    finger_speed: float = np.pi / 0.1
    close_lead_s: float = 0.015
    follow_decel: float = 120.0
    follow_jerk: float = 2.0e4
    brake_torque_fraction: float = 0.8
    brake_jerk: float = 2.0e5
    hand: bool = True
    lost_ball_s: float = 0.03
    decline_ratio: float = 3.0
    on_palm_m: float = 0.03
    learned_speed_margin: float = 0.1

    def __post_init__(self) -> None:
        if not self.learned_speed_margin >= 0:
            raise InvalidParameter(
                f"learned_speed_margin must be >= 0 (inf: alpha* for every flight), "
                f"got {self.learned_speed_margin}"
            )


class CatchController:
    """The controller: holds the state between cycles.

    Args:
        robot: the arm (its profile gives the limits).
        learned: the learned mapping (α*, structure) for this arm and profile.
        config: gains and hand timing.
        use_fast: evaluate the mapping with generated C (else the reference).
        q_ready: the waiting pose [rad].
        dt_s: the control period [s].

    Attributes (for inspection; evaluation reads only the commands): ``phase``, ``t0_s``
    (motion start), ``t_catch_s``, ``t_rest_s``, ``failure``, ``alpha`` (this throw's
    corrected coefficients), ``alpha_learned`` (whether they were corrected from α*,
    or from 0 for a flight outside α*'s speeds).

    A controller can be pickled and deep-copied before or while tracking a throw and after
    ``reset()``: the copy builds its compiled parts again and steps as the original does.
    Not while a Ruckig trajectory of its is under way (the follow-through, the brake, the
    rest after them; a predictive controller's plan): Ruckig's objects cannot be copied,
    and a TypeError says so. A worker process makes its own controller by name instead,
    :func:`catchmap.control.registry.make_controller` (what campaigns do).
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
        self._tau_max = robot.tau_max.tolist()
        self.servo = Servo(np.array(config.kp), np.array(config.kd), robot.tau_max)
        self.hand = Hand(
            config.fingers_open,
            config.fingers_closed,
            config.finger_speed,
            config.close_lead_s,
            config.hand,
            dt_s,
        )
        fraction = config.brake_torque_fraction
        self.shield = LimitShield(
            robot,
            braking_deceleration(robot, fraction),
            dt_s,
            arm_decel=coupled_deceleration(robot, fraction),
            torque_fraction=fraction,
        )
        self.fast = None
        if use_fast:
            from catchmap.mapping.fast import FastMapping

            self.fast = FastMapping(self.mapping)
        self._guard = Guard(
            _Unguarded(self),
            robot,
            self.servo.kd,
            finger_range(robot),
            self.q_ready,
            config.fingers_open,
            dt_s,
        )
        # Compiled cycles stand in for this class's own cycle only (not a subclass's).
        self._compiled = compiled_cycles(self) if type(self) is CatchController else None
        self.reset()

    def __getstate__(self) -> dict:
        """What a copy is made of (pickle, ``copy.deepcopy``): everything but the C parts
        (the compiled mapping and cycles, CasADi and ctypes objects), which the copy builds
        again from the same settings, the mapping's warm start kept.

        Raises:
            TypeError: a Ruckig trajectory of this controller is under way (see the class's
                docstring).
        """
        if self._phase_object is not None:
            raise _not_copyable(self, f"its {self.phase} phase")
        state = {**self.__dict__, "_compiled": None, "fast": None}
        if self.fast is not None:
            state["_fast_warm"] = self.fast.q_map.copy()
        return state

    def __setstate__(self, state: dict) -> None:
        warm = state.pop("_fast_warm", None)
        self.__dict__.update(state)
        if warm is not None:
            from catchmap.mapping.fast import FastMapping

            self.fast = FastMapping(self.mapping)
            # What the compiled mapping carries from cycle to cycle: α and the warm start.
            self.fast.start(self.mapping.zero_alpha() if self.alpha is None else self.alpha, warm)
        self._compiled = compiled_cycles(self) if type(self) is CatchController else None

    def reset(self) -> None:
        """Back to waiting, before a new throw."""
        self.phase = "wait"
        self.t0_s = self.t_catch_s = self.t_rest_s = None
        self.failure = ""
        self.alpha = None
        self.alpha_learned = None
        self.hand.reset()
        self._s_prev = None
        self._catch_fraction = None
        self._q_warm = None
        self._qdd_des = np.zeros(self.robot.nq)
        self._last = None
        self._phase_object = None
        self._hold_q = self.q_ready.copy()
        self._t_ball = None
        self._premapped = False  # the mapping's cycle already ran this cycle (compiled)
        self.shield.reset()
        self._guard.reset()

    @property
    def watching(self) -> bool:
        """Whether the ball still matters to this controller: before the catch (``wait``,
        ``track``); after it, and after a decline or a fault, it moves on its own
        reference and never looks at the ball again until ``reset()``."""
        return self.phase in ("wait", "track")

    @property
    def t_close_s(self) -> float | None:
        """When the hand was told to close [s] (None: not yet)."""
        return self.hand.t_close_s

    def step(self, time_s: float, ball: BallState | None, joints: JointState) -> Command:
        """One control cycle: the torque to apply now and the finger targets.

        Never raises; the command is finite and within the limits whatever it is given
        (:class:`catchmap.control.guard.Guard`): a ball state that is not finite or not
        physical is no measurement, and a joint state that is not finite (or a fault
        inside) latches gravity compensation with damping (phase ``fault``). At rest the
        cycle, and while tracking the cycle with a ball measured, run compiled where they
        can (:mod:`catchmap.control.compiled`: the same command).
        """
        compiled = self._compiled
        if compiled is not None and self.phase in ("hold", "track"):
            try:
                if self.phase == "hold":
                    command = compiled.hold(time_s, joints)
                else:
                    command = compiled.track(time_s, ball, joints)
            except Exception:  # raised before its C ran: nothing changed, the guard's cycle
                # runs this one (a bad input is this cycle's: the next one is compiled again)
                command, self._premapped = None, False
            if command is not None:
                if self._guard.fault:  # raised after (CompiledCycles.track): a fault
                    self.phase, self.failure = "fault", self._guard.fault
                return command
        command = self._guard.step(time_s, ball, joints)
        self._premapped = False
        if self._guard.fault:
            self.phase, self.failure = "fault", self._guard.fault
        return command

    def _guarded_step(self, time_s: float, ball: BallState | None, joints: JointState):
        started = self.t0_s is None
        tau, fingers, q_des, qd_des = self._step(time_s, ball, joints.q, joints.qd)
        fraction, self._catch_fraction = self._catch_fraction, None
        started = started and self.t0_s is not None
        return Command(tau, fingers, self.phase, q_des, qd_des, started, fraction, self.failure)

    def _step(self, time_s, ball, q, qd) -> _Output:
        """This cycle's (τ, finger targets, q_d, q̇_d), the phase moved on as it ends."""
        if self.phase == "wait" and ball is not None and ball.valid:
            self._start(time_s, ball, q, qd)
        if self.phase == "track":
            if ball is not None and ball.valid:
                command = self._track(time_s, ball, q, qd)
            elif time_s - self._t_ball > self.config.lost_ball_s:
                self._fail(q, qd, f"ball lost for {1e3 * (time_s - self._t_ball):.0f} ms")
                command = None
            else:
                # No new measurement: keep the last desired motion (a real system would
                # predict; the estimator does that before the controller sees it).
                command = self._track_command(q, qd)
            if command is not None:
                return command
        if self.phase == "follow":
            command = self._following(time_s, q, qd)
            if command is not None:
                return command
        if self.phase == "brake":
            return self._braking(time_s, q, qd)
        return self._hold(q, qd)

    # --- track: the direct mapping -------------------------------------------------------

    def _start(self, time_s, ball, q, qd) -> None:
        try:
            state0 = self.mapping.start_terms(ball.p, ball.v, ball.a)
        except MappingError as exc:
            self._fail(q, qd, f"mapping: {exc}")
            return
        self.alpha_learned = self._learned_covers(ball.v)
        base = self.learned.alpha if self.alpha_learned else self.mapping.zero_alpha()
        self.alpha = start_correction(
            base, state0.phi, state0.phi_d, q - state0.q_c, qd - state0.qd_c
        )
        self._q_warm = state0.q_map
        if self.fast is not None:
            self.fast.start(self.alpha, self._q_warm)
        self.t0_s = self._t_ball = time_s
        self.phase = "track"

    def _learned_covers(self, v_ball) -> bool:
        """Whether the ball's speed now is within the speeds α* was learned over (see
        ``ControllerConfig.learned_speed_margin``)."""
        span, margin = self.learned.start_speeds, self.config.learned_speed_margin
        if span is None or margin == math.inf:
            return True
        speed = math.sqrt(sum(x * x for x in v_ball.tolist()))
        return span[0] * (1.0 - margin) <= speed <= span[1] * (1.0 + margin)

    def _mapping_cycle(self, time_s, ball, q, qd):
        """The mapping at this ball state: (q_d, q̇_d, τ_d, s, the time to the catch [s] or
        None while s does not rise), or None if it failed."""
        spec = self.mapping.spec
        if self.fast is not None:
            if self._premapped:  # the compiled tracking cycle ran it, then handed over
                self._premapped = False
            else:
                self.fast.cycle(ball.p, ball.v, ball.a)
            if not self.fast.residual <= MAX_MAPPING_RESIDUAL_M:
                self._fail(q, qd, f"mapping: residual {self.fast.residual:.1e} m")
                return None
            fast = self.fast
            self._qdd_des = fast.qdd.copy()
            s = self.mapping.s(fast.q_map)
            return fast.q, fast.qd, fast.tau, s, _time_to(s, fast.qd_map[spec.elbow_slot])
        try:
            st = self.mapping.motion(self.alpha, ball.p, ball.v, ball.a, self._q_warm)
        except MappingError as exc:
            self._fail(q, qd, f"mapping: {exc}")
            return None
        self._q_warm = st.q_map
        self._qdd_des = st.qdd
        s = self.mapping.s(self._q_warm)
        return st.q, st.qd, st.tau, s, _time_to(s, st.qd_c[spec.elbow])

    def _track(self, time_s, ball, q, qd):
        if self._s_prev is not None and self._on_palm(ball.p, q):
            self.hand.close_now(time_s)
            self.t_catch_s, self._catch_fraction = time_s, 1.0
            self._begin_follow(q, qd)
            return None
        cycle = self._mapping_cycle(time_s, ball, q, qd)
        if cycle is None:
            return None
        q_d, qd_d, tau_d, s, time_to_catch = cycle
        self._t_ball = time_s
        ratio = self.config.decline_ratio
        demands = zip(tau_d.tolist(), self._tau_max, strict=True)
        if not all(abs(x) / m <= ratio for x, m in demands):
            demand = np.abs(tau_d) / self.robot.tau_max
            joint = int(np.nanargmax(demand)) + 1
            self._fail(
                q,
                qd,
                f"declined: the mapping asks {np.max(demand):.1f}x J{joint}'s torque limit "
                f"(more than {self.config.decline_ratio:g}x)",
            )
            return None
        self._last = (q_d.copy(), qd_d.copy(), tau_d.copy())
        # Close the hand at the predicted catch time less the fingers' closing time.
        if time_to_catch is not None:
            self.hand.close_if_due(time_s, time_to_catch)
        s_prev, self._s_prev = self._s_prev, s
        if s >= 0.0:
            self.t_catch_s = time_s
            # Where in the last period s crossed 0 (1 = now), for exact catch measurements.
            self._catch_fraction = 1.0 if s_prev is None else float(-s_prev / (s - s_prev))
            self._begin_follow(q, qd)
            return None
        return self._track_command(q, qd)

    def _on_palm(self, p_ball, q) -> bool:
        """Whether the ball, as seen, is on the palm: no farther out along the palm's
        normal than the catch frame (where a held ball's centre sits) and within
        ``on_palm_m`` of the palm's axis."""
        if not self.config.on_palm_m > 0:
            return False
        origin, axes = self.robot.catch_pose(q)
        offset = p_ball - origin
        out = float(axes[:, 2] @ offset)
        return (
            out <= 0.0 and float(np.linalg.norm(offset - out * axes[:, 2])) <= self.config.on_palm_m
        )

    def _track_command(self, q, qd) -> _Output:
        q_d, qd_d, tau_d = self._last
        ref, tau = self._shielded_torque(Reference(q_d, qd_d, self._qdd_des), tau_d, q, qd)
        return tau, self.hand.targets(), ref.q, ref.qd

    def _shielded_torque(self, ref: Reference, tau_ff, q, qd) -> tuple[Reference, np.ndarray]:
        """The reference the limit shield lets through and the servo's torque on it, with
        ``tau_ff`` [N m] as the feed-forward where the shield passes ``ref`` unchanged (then
        compiled, where it is) and the shaped reference's inverse dynamics where it shapes
        it."""
        tau = None if self._compiled is None else self._compiled.servo(ref, tau_ff, q, qd)
        if tau is not None:
            return ref, tau
        ref, shaped = self.shield.shape(ref, q, qd)
        if shaped:
            tau_ff = self.robot.inverse_dynamics(ref.q, ref.qd, ref.qdd)
        return ref, self.servo.torque(tau_ff, ref.q, ref.qd, q, qd)

    # --- after the catch -----------------------------------------------------------------

    def _begin_follow(self, q, qd) -> None:
        cfg = self.config
        follow = FollowThrough(
            self.robot,
            q,
            qd,
            self.mapping.spec.mapped,
            cfg.follow_decel,
            cfg.follow_jerk,
            self.dt_s,
        )
        if follow.speed < 1e-3:
            self._begin_brake(q, qd)
            return
        self._phase_object, self.phase = follow, "follow"

    def _begin_brake(self, q, qd) -> None:
        cfg = self.config
        self._phase_object = Brake(
            self.robot, q, qd, self._qdd_des, cfg.brake_torque_fraction, cfg.brake_jerk, self.dt_s
        )
        self.phase = "brake"

    def _following(self, time_s, q, qd):
        ref = self._phase_object.reference()
        if ref is None:
            self._begin_brake(q, qd)  # near a singularity or a limit: stop in joint space
            return None
        self._qdd_des = ref.qdd
        return self._reference_command(time_s, ref, q, qd)

    def _braking(self, time_s, q, qd) -> _Output:
        return self._reference_command(time_s, self._phase_object.reference(), q, qd)

    def _reference_command(self, time_s, ref: Reference, q, qd) -> _Output:
        """Computed torque on a phase's reference; at the phase's end, rest begins."""
        tau_ff = self.robot.inverse_dynamics(ref.q, ref.qd, ref.qdd)
        ref, tau = self._shielded_torque(ref, tau_ff, q, qd)
        if self._phase_object.finished:
            self.phase, self.t_rest_s, self._hold_q = "hold", time_s, ref.q
        return tau, self.hand.targets(), ref.q, ref.qd

    def _hold(self, q, qd) -> _Output:
        zero = np.zeros(self.robot.nq)
        rest = Reference(self._hold_q, zero, zero)
        ref, tau = self._shielded_torque(rest, self.robot.gravity(q), q, qd)
        return tau, self.hand.targets(), ref.q.copy(), ref.qd

    def _fail(self, q, qd, why: str) -> None:
        self.failure = why
        self._qdd_des = np.zeros(self.robot.nq)
        self._begin_brake(q, qd)


def _time_to(s: float, s_dot: float) -> float | None:
    """The time until s reaches 0 at its rate ṡ [s]; None where it does not rise."""
    return -s / s_dot if s_dot > 0 else None


def _not_copyable(controller, what: str) -> TypeError:
    """The refusal to copy ``controller`` while ``what`` (Ruckig's) is under way."""
    return TypeError(
        f"a {type(controller).__name__} cannot be copied while {what} is under way "
        "(Ruckig's trajectories cannot be pickled): copy it before the throw or after "
        "reset(), or make one in each worker by name with "
        "catchmap.control.registry.make_controller(name, robot, learned, config)"
    )


class _Unguarded:
    """The controller's own cycle, as the guard calls it (its state is reset with it)."""

    def __init__(self, controller: CatchController) -> None:
        self.controller = controller

    def reset(self) -> None:
        """The controller resets its own state."""

    def step(self, time_s, ball, joints) -> Command:
        return self.controller._guarded_step(time_s, ball, joints)


def finger_range(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The finger joints' limits in the arm's URDF [rad], (low, high), shape (6,) each."""
    from catchmap.arm.robot import FINGER_JOINTS, build_full_model

    full = build_full_model(robot.urdf_path)
    ids = [full.joints[full.getJointId(name)].idx_q for name in FINGER_JOINTS]
    return full.lowerPositionLimit[ids].copy(), full.upperPositionLimit[ids].copy()
