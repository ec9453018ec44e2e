"""One throw end to end: where the ball comes from, the closed loop in MuJoCo, the verdict.

Success is physical and strict (DESIGN §2, :meth:`catchmap.evaluation.monitor.Monitor.judge`):
the fingers closed by their measured angles, the ball's centre in the cage of palm and
fingers from its first hand contact to the end, in touch with the hand, and the arm at
measured rest for the last 0.5 s.
"""

from __future__ import annotations

import functools
import math
import time
import zlib
from dataclasses import dataclass, field

import numpy as np

from catchmap.arm.robot import Q_READY, Robot
from catchmap.ball.flight import flight_states
from catchmap.ball.params import DEFAULT_BALL, BallParams
from catchmap.ball.throw import Throw
from catchmap.control.types import Controller, JointState
from catchmap.errors import MappingError, SimulationError, UnreachableThrow
from catchmap.evaluation.cage import Cage
from catchmap.evaluation.monitor import RUN_AFTER_S, SHAKE_ACCEL_MPS2, SHAKE_EACH_S, Monitor
from catchmap.evaluation.record import Log, ThrowRecord
from catchmap.evaluation.timing import CycleLog
from catchmap.mapping.fast import FastTrace
from catchmap.mapping.mapping import Mapping
from catchmap.mapping.trace import catch_feasibility
from catchmap.perception.pipeline import IdealVision, make_pipeline
from catchmap.sim.joints import JointConfig, JointPath
from catchmap.sim.simulation import Simulation, mujoco_warnings


@dataclass
class Rig:
    """What throws run on, built once and reused: the arm, the scene, the controller and
    what it sees.

    Attributes:
        robot: the arm (limits for the measurements). sim: the MuJoCo scene.
        controller: any :class:`catchmap.control.types.Controller`.
        mapping: the mapping whose catching surface defines a throw's feasibility (an
            analysis of the throw, not something the controller sees).
        sensor: ``IdealVision`` or a ``VisionPipeline`` on ``sim``. vision: its mode.
        ball: the nominal ball's parameters. q_start: the arm's pose at the start [rad].
        trace: a :class:`catchmap.mapping.fast.FastTrace` of ``mapping`` (compiled) for
            the feasibility analysis; None: the reference mapping solves it.
        joints: what stands between the arm and the controller (encoders, the velocity
            estimate, the actuation delay and lag); None: exact joints, torque at once.
    """

    robot: Robot
    sim: Simulation
    controller: Controller
    mapping: Mapping
    sensor: object
    vision: str
    ball: BallParams = DEFAULT_BALL
    q_start: np.ndarray = field(default_factory=Q_READY.copy)
    trace: object | None = None
    joints: JointPath | None = None

    @functools.cached_property
    def cage(self) -> Cage:
        """The hand's cage in the rig's scene (the envelope's bound reads its size)."""
        return Cage(self.sim.model)


def build_rig(
    profile: str = "highspeed",
    learned=None,
    mapping_path=None,
    config=None,
    controller: Controller | None = None,
    controller_name: str = "direct",
    vision: str = "ideal",
    vision_config=None,
    estimator_config=None,
    ball: BallParams = DEFAULT_BALL,
    q_start: np.ndarray = Q_READY,
    joint_config: JointConfig | None = None,
) -> Rig:
    """A rig for ``profile``.

    Args:
        learned: the learned mapping; else the one in ``mapping_path``; else the shipped one.
        config: settings of the default controller, the direct mapping's
            :class:`catchmap.control.direct.CatchController` (``hand=False``: no hand).
        controller: another controller to run instead; else the one called
            ``controller_name`` (:mod:`catchmap.control.registry`: ``direct``, ``direct0``,
            ``predictive``, ``predict-once``, ``intercept``, ``intercept-oracle`` or a
            registered one).
        vision: ``ideal`` (the simulation's true ball state), ``stereo`` (cameras with
            rasterized discs, triangulation, the estimator) or ``rendered`` (the same from
            MuJoCo's rendered frames). vision_config, estimator_config: their settings.
        q_start: the arm's pose when a throw starts [rad] (the ready pose).
        joint_config: the encoders, velocity estimate and actuation the controller has
            (default :class:`catchmap.sim.joints.JointConfig`: a real WAM's).
    """
    from catchmap.control.registry import make_controller
    from catchmap.mapping.learned import load_default_mapping, load_mapping

    robot = Robot(profile)
    if learned is None:
        learned = load_mapping(mapping_path, robot) if mapping_path else load_default_mapping(robot)
    if controller is None:
        controller = make_controller(controller_name, robot, learned, config)
    sim = Simulation(profile, ball)
    if vision == "ideal":
        sensor = IdealVision(sim, ball)
    else:
        sensor = make_pipeline(sim, vision, vision_config, estimator_config, ball)
    mapping = Mapping(robot, learned.spec)
    trace = FastTrace(mapping)
    joint_config = JointConfig() if joint_config is None else joint_config
    joints = None if joint_config.is_exact else JointPath(joint_config, robot.nq, sim.dt_s)
    q_start = np.asarray(q_start)
    return Rig(robot, sim, controller, mapping, sensor, vision, ball, q_start, trace, joints)


def _feasibility(rig: Rig, throw: Throw):
    """The throw's catch_feasibility on its true flight (its ``ratio``: the joint speeds
    the catch requires over the limits, > 1 where no mapping can velocity-match it); None
    where l_c⁻¹ fails on it.

    Raises:
        UnreachableThrow: the flight never crosses the catching surface.
    """
    try:
        states = flight_states(throw, rig.ball)
        return catch_feasibility(rig.mapping, states, throw.name, rig.trace)
    except MappingError:
        return None


def run_throw(
    throw: Throw,
    rig: Rig | None = None,
    log: Log | None = None,
    trace: list | None = None,
    cycles: CycleLog | None = None,
    **options,
) -> ThrowRecord:
    """Simulate one throw against the rig's controller.

    Every throw is simulated: one whose flight never crosses the catching surface too (the
    controller still sees it and must stay safe), recorded ``unreachable`` unless caught.

    Args:
        rig: reuse this rig (campaigns); else one is built from ``options`` (see
            :func:`build_rig`: ``profile``, ``learned``, ``config``, ``controller``,
            ``vision``, ...).
        log: filled with the per-step history when given.
        trace: filled with (t [s], ball centre [m]) at every step when given.
        cycles: filled with each controller cycle's wall-clock time when given.

    Returns:
        the throw's :class:`ThrowRecord`.
    """
    from catchmap.evaluation.envelope import catchability

    rig = rig or build_rig(**options)
    try:
        feasibility, unreachable = _feasibility(rig, throw), False
    except UnreachableThrow:
        feasibility, unreachable = None, True
    catch_ratio = float("nan") if feasibility is None else float(np.max(feasibility.ratio))
    envelope = catchability(rig.mapping, throw, rig.q_start, rig.cage, feasibility, rig.ball)
    monitor = simulate(rig, throw, log, trace, cycles=cycles)
    success, reason = monitor.judge(envelope.catchable)
    if unreachable and not success and reason != "not catchable":
        reason = "unreachable"
    return _record(throw.name, success, reason, monitor, catch_ratio, envelope)


def simulate(
    rig: Rig,
    throw: Throw,
    log: Log | None = None,
    trace: list | None = None,
    max_steps: int | None = None,
    cycles: CycleLog | None = None,
) -> Monitor:
    """The closed loop at the scene's time step until the throw is over (the rig reset for
    it first); returns what was measured, to be judged.

    Once the controller says it no longer watches the ball (``watching`` False: after the
    catch, a decline or a fault), its cycles get no ball and the cameras form no frames
    for them: nothing reads them then (its records are the same either way).

    Args:
        max_steps: the most steps the loop takes (default: the throw's span at the scene's
            time step, and a few more), whatever MuJoCo's clock says: one more is an error.
        cycles: filled with the wall-clock time [ns] of each ``controller.step`` when
            given (the machine's, not the simulation's), and which first had the ball.

    Raises:
        SimulationError: MuJoCo found the scene unstable and reset it (its clock then goes
            back to 0: the loop would replay the throw for ever), or the loop did not end
            within ``max_steps``.
    """
    sim, controller, joints = rig.sim, rig.controller, _joints(rig)
    controller.reset()
    sim.reset(rig.q_start, throw)
    observe = getattr(controller, "observe_flight", None)
    if observe is not None:  # an analysis controller (an oracle) is given the true flight
        observe(flight_states(throw, rig.ball))
    # Each throw's image noise is its own, whatever worker or order runs it.
    rig.sensor.reset(seed=zlib.crc32(throw.name.encode("utf-8", "surrogateescape")))
    monitor = Monitor(sim, rig.robot, estimate_errors=rig.vision != "ideal")
    sensor, data, t_end = rig.sensor, sim.data, throw.t_s[-1] + RUN_AFTER_S
    t = float(data.time)
    if max_steps is None:
        max_steps = math.ceil((t_end - t) / sim.dt_s) + 10 if t < t_end else 0
    steps_left = max_steps
    watching = True
    with mujoco_warnings() as said:
        while t < t_end:
            q, qd = sim.arm_state()
            if trace is not None:
                trace.append((t, sim.ball_position()))
            watching = watching and getattr(controller, "watching", True)
            ball = sensor(t) if watching else None
            monitor.before_step(ball)
            sensed = joints.sense(q, qd)
            tick = time.perf_counter_ns()
            command = controller.step(t, ball, sensed)
            if cycles is not None:
                cycles.add(time.perf_counter_ns() - tick, ball is not None)
            if log is not None:
                log.append(t, q, command, data.qpos)
            sim.step(joints.actuate(command.tau), command.q_fingers)
            monitor.after_step(t, command, q, qd)  # the truth, not the encoders'
            if monitor.done(t):
                break
            t_next, steps_left = float(data.time), steps_left - 1
            if not t_next > t:  # MuJoCo reset the scene (or its clock stands still)
                raise SimulationError(_unstable(throw, sim, t, t_next, said))
            if steps_left <= 0 and t_next < t_end:
                raise SimulationError(
                    f"throw {throw.name!r}: the simulation did not end within {max_steps} "
                    f"steps (at t = {t_next:.3f} s of {float(t_end):.3f} s)"
                )
            t = t_next
        monitor.finish()
        if monitor.holds():
            _shake(rig, monitor, joints)
    if sim.instability():  # a reset that did not put the clock back (at its first steps)
        raise SimulationError(_unstable(throw, sim, t, float(data.time), said))
    return monitor


class _Exact:
    """Exact joints, the torque at once (no :class:`JointPath`)."""

    def sense(self, q: np.ndarray, qd: np.ndarray) -> JointState:
        return JointState(q, qd)

    def actuate(self, tau: np.ndarray) -> np.ndarray:
        return tau


def _joints(rig: Rig):
    """The rig's joint path reset for a throw from its start pose, or exact joints."""
    if rig.joints is None:
        return _Exact()
    rig.joints.reset(rig.q_start)
    return rig.joints


def _shake(rig: Rig, monitor: Monitor, joints) -> None:
    """The judge's shake (:data:`catchmap.evaluation.monitor.SHAKE_ACCEL_MPS2`): the ball
    pushed along the palm's axes, each way in turn, while the controller holds on (its
    cycles get no ball). Its steps are not the controller's task: nothing else is measured
    on them."""
    sim, controller = rig.sim, rig.controller
    axes = sim.data.xmat[monitor.cage.palm].reshape(3, 3).T.copy()  # rows: the palm's axes
    steps = max(1, round(SHAKE_EACH_S / sim.dt_s))
    for k, direction in enumerate([sign * axis for axis in axes for sign in (1.0, -1.0)]):
        sim.shake_accel = SHAKE_ACCEL_MPS2 * direction
        for step in range(steps):
            q, qd = sim.arm_state()
            command = controller.step(float(sim.data.time), None, joints.sense(q, qd))
            sim.step(joints.actuate(command.tau), command.q_fingers)
            monitor.shake_step(last=k == 5 and step == steps - 1)
    sim.shake_accel = None


def _unstable(throw: Throw, sim: Simulation, t: float, t_next: float, said: list) -> str:
    """Why the simulation of ``throw`` stopped at ``t`` [s], in one line."""
    found = sim.instability()
    if not found:
        return f"throw {throw.name!r}: the simulation's clock went from {t:.4f} s to {t_next:.4f} s"
    words = f" (MuJoCo: {said[0]})" if said else ""
    return (
        f"throw {throw.name!r}: MuJoCo found the simulation unstable by t = {t:.3f} s, "
        f"{found}, and reset it{words}"
    )


def _record(name, success, reason, monitor: Monitor, catch_ratio: float, envelope) -> ThrowRecord:
    def num(x) -> float:
        return float("nan") if x is None else float(x)

    return ThrowRecord(
        name=name,
        success=success,
        reason=reason,
        t0_s=num(monitor.t0_s),
        t_catch_s=num(monitor.t_catch_s),
        pos_error_m=monitor.pos_err,
        rel_speed_mps=monitor.rel_speed,
        contact_speed_mps=monitor.contact_speed,
        peak_tau_ratio=monitor.peak_tau.round(4).tolist(),
        peak_qd_ratio=monitor.peak_qd.round(4).tolist(),
        cost=float(np.mean(monitor.cost_terms)) if monitor.cost_terms else float("nan"),
        tracking_error_rad=monitor.tracking,
        catch_speed_ratio=catch_ratio,
        joint_limit_margin_rad=float(monitor.margin),
        est_pos_error_m=monitor.est_pos_err,
        est_vel_error_mps=monitor.est_vel_err,
        first_contact_s=num(monitor.sim.first_contact_s),
        replay_error_m=monitor.sim.replay_error_m,
        catch_kind=monitor.catch_kind(success),
        contact_gap_s=monitor.longest_gap_s if monitor.touched_hand else float("nan"),
        sim_steps=monitor.steps,
        held_fingers=monitor.held_fingers,
        shake_passed=monitor.shake_passed,
        catchable=envelope.catchable,
        catchable_why=envelope.why,
        matched_on_surface=envelope.matched_on_surface,
        matched_why=envelope.matched_why,
        time_left_s=envelope.time_left_s,
    )
