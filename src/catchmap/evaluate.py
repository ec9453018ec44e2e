"""Catching in simulation: one throw end to end, and Monte Carlo over many.

Success is physical (DESIGN §2): the hand closed, and the ball still held (touching the
hand, not the floor) 0.5 s after the arm has braked to rest.
"""

from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass, field

import numpy as np

from catchmap.ball import DEFAULT_BALL, BallParams, Throw, acceleration, flight_states
from catchmap.control import BallState, CatchController, ControllerConfig, JointState
from catchmap.errors import MappingError, UnreachableThrow
from catchmap.mapping import catch_feasibility
from catchmap.robot import Q_READY, Robot

HOLD_AFTER_REST_S = 0.5
_HAND_BODIES = ("palm", *(f"f{k}_{p}" for k in (1, 2, 3) for p in ("proximal", "distal")))


@dataclass(frozen=True)
class ThrowRecord:
    """What happened to one throw (JSON-ready).

    Attributes:
        name: the throw. success: caught and held. reason: why it missed ("" if caught):
        ``unreachable``, ``infeasible`` (the catch needs more joint speed than the limits),
        ``mapping`` (the mapping failed), ``hit before the catch`` (the ball struck the arm or
        hand before the hand was there), ``bounced off`` (touched the hand, not kept),
        ``dropped from the hand``, ``missed`` (never touched the hand).
        t0_s, t_catch_s: motion start and catch times [s] (NaN if none).
        pos_error_m, rel_speed_mps: hand-ball distance and relative speed at the catch,
            interpolated to the instant s crossed 0 within the control period.
        contact_speed_mps: ball speed relative to the catch point when it first touches the
            hand (low for a velocity-matched catch, the impact speed otherwise).
        peak_tau_ratio, peak_qd_ratio: peak |τ|/τ_max and |q̇|/ω_max per joint, commanded
            and measured over the whole run.
        cost: E of eq. 11 over t0..t_c, from the commanded torque and the measured speed.
        tracking_error_rad: largest |q_d − q| over t0..t_c.
        catch_speed_ratio: largest required |J⁻¹ṙ_o| / ω_max at the catch.
        est_pos_error_m, est_vel_error_mps: the ball estimate's position and velocity
            error at the catch (NaN with ideal vision).
        joint_limit_margin_rad: smallest distance to a joint limit over the run (< 0 crossed).
    """

    name: str
    success: bool
    reason: str
    t0_s: float
    t_catch_s: float
    pos_error_m: float
    rel_speed_mps: float
    contact_speed_mps: float
    peak_tau_ratio: list
    peak_qd_ratio: list
    cost: float
    tracking_error_rad: float
    catch_speed_ratio: float
    joint_limit_margin_rad: float
    est_pos_error_m: float = float("nan")
    est_vel_error_mps: float = float("nan")


@dataclass
class Log:
    """Per-step history of a run, for plots and pictures."""

    t_s: list = field(default_factory=list)
    q: list = field(default_factory=list)
    q_des: list = field(default_factory=list)
    tau: list = field(default_factory=list)
    phase: list = field(default_factory=list)
    qpos: list = field(default_factory=list)


class IdealVision:
    """The ball's true state from the simulation, with the flight model's acceleration."""

    def __init__(self, sim, ball: BallParams = DEFAULT_BALL) -> None:
        self.sim, self.ball = sim, ball

    def __call__(self, time_s: float) -> BallState:
        v = self.sim.ball_velocity()
        return BallState(time_s, self.sim.ball_position(), v, acceleration(v, self.ball))


def run_throw(
    throw: Throw,
    profile: str = "highspeed",
    learned=None,
    config: ControllerConfig | None = None,
    freeze_arm: bool = False,
    log: Log | None = None,
    ball: BallParams = DEFAULT_BALL,
    sim=None,
    controller: CatchController | None = None,
    vision: str = "ideal",
    vision_config=None,
    estimator_config=None,
    pipeline=None,
) -> ThrowRecord:
    """Simulate one throw against the catching controller.

    Args:
        learned: the mapping (default: the shipped one for the profile).
        config: controller settings (``hand=False``: the fingers never close).
        freeze_arm: hold the arm in its ready pose (an experiment without the mapping).
        log: filled with the history when given.
        sim, controller: reuse these (Monte Carlo), else built here.
        vision: ``ideal`` (the simulation's true ball state), ``stereo`` (cameras with
            rasterized discs, triangulation, the estimator) or ``rendered`` (the same from
            MuJoCo's rendered frames). vision_config, estimator_config: their settings.
        pipeline: a :class:`catchmap.estimate.VisionPipeline` on ``sim`` to reuse.
    """
    from catchmap.mapping_file import load_default_mapping
    from catchmap.sim import Simulation

    robot = controller.robot if controller is not None else Robot(profile)
    if controller is None:
        learned = learned or load_default_mapping(robot)
        controller = CatchController(robot, learned, config or ControllerConfig())
    controller.reset()
    nan = float("nan")
    if throw.v_release is None:
        # A recorded throw flies in the simulation as the flight fitted to its samples (its
        # first sample may be missing, and the samples carry noise).
        try:
            states = flight_states(throw, ball)
        except UnreachableThrow:
            return _unreachable(throw.name)
        throw = Throw(states.t_s, states.p, throw.name, throw.p_aim, states.v[0])
    try:
        feas = catch_feasibility(controller.mapping, flight_states(throw, ball), throw.name)
        catch_ratio = float(np.max(feas.ratio))
    except (UnreachableThrow, MappingError):
        return _unreachable(throw.name)

    sim = sim or Simulation(profile, ball)
    sim.reset(Q_READY, throw)
    if vision == "ideal":
        see = IdealVision(sim, ball)
    else:
        if pipeline is None:
            pipeline = make_pipeline(sim, vision, vision_config, estimator_config, ball)
        pipeline.reset()
        pipeline.vision.reset(seed=zlib.crc32(throw.name.encode()))
        see = pipeline
    est_pos_err = est_vel_err = nan
    est_now = (nan, nan)
    model, data, idx = sim.model, sim.data, sim.index
    ball_geom = model.geom("ball").id
    hand_bodies = {model.body(b).id for b in _HAND_BODIES}
    floor_geom = model.geom("floor").id
    peak_tau = np.zeros(4)
    peak_qd = np.zeros(4)
    margin = np.inf
    tracking, cost_terms = 0.0, []
    touched_hand = touched_other_first = False
    pos_err = rel_speed = contact_speed = nan
    t_end = throw.t_s[-1] + 1.5
    rel_prev = rel_now = None
    while data.time < t_end:
        t = float(data.time)
        q, qd = sim.arm_state()
        if np.isnan(pos_err):
            rel_prev, rel_now = (
                rel_now,
                (
                    data.xpos[idx.catch_body] - sim.ball_position(),
                    _body_velocity(sim, idx.catch_body) - sim.ball_velocity(),
                ),
            )
        ball_state = see(t)
        if vision != "ideal" and ball_state.valid:
            est_now = (
                float(np.linalg.norm(ball_state.p - sim.ball_position())),
                float(np.linalg.norm(ball_state.v - sim.ball_velocity())),
            )
        command = controller.step(t, ball_state, JointState(q, qd))
        tau = command.tau
        if freeze_arm:
            tau = np.clip(
                robot.gravity(q) + controller.kp * (Q_READY - q) - controller.kd * qd,
                -robot.tau_max,
                robot.tau_max,
            )
        if log is not None:
            log.t_s.append(t), log.q.append(q), log.q_des.append(command.q_des)
            log.tau.append(np.array(tau)), log.phase.append(command.phase)
            log.qpos.append(data.qpos.copy())
        sim.step(tau, command.q_fingers)
        peak_tau = np.maximum(peak_tau, np.abs(tau) / robot.tau_max)
        peak_qd = np.maximum(peak_qd, np.abs(qd) / robot.qd_max)
        margin = min(margin, float(np.min(q - robot.q_min)), float(np.min(robot.q_max - q)))
        if command.phase == "track":
            tracking = max(tracking, float(np.max(np.abs(command.q_des - q))))
            cost_terms.append(np.sum((tau / robot.tau_max) ** 2 + (qd / robot.qd_max) ** 2))
        if controller.t_catch_s is not None and np.isnan(pos_err) and vision != "ideal":
            est_pos_err, est_vel_err = est_now
        if controller.t_catch_s is not None and np.isnan(pos_err):
            # Hand minus ball at the crossing, interpolated within the control period: the
            # controller saw s >= 0 at this cycle, from the state before this step.
            u = controller.catch_fraction if rel_prev is not None else 1.0
            before = rel_prev if rel_prev is not None else rel_now
            pos_err = float(np.linalg.norm(before[0] + u * (rel_now[0] - before[0])))
            rel_speed = float(np.linalg.norm(before[1] + u * (rel_now[1] - before[1])))
        for c in data.contact[: data.ncon]:
            g1, g2 = int(c.geom[0]), int(c.geom[1])
            if ball_geom not in (g1, g2):
                continue
            other = g2 if g1 == ball_geom else g1
            if int(model.geom_bodyid[other]) in hand_bodies:
                if not touched_hand:
                    contact_speed = float(
                        np.linalg.norm(_body_velocity(sim, idx.catch_body) - sim.ball_velocity())
                    )
                touched_hand = True
            elif other != floor_geom and not touched_hand:
                touched_other_first = True
        if controller.t_rest_s is not None and t > controller.t_rest_s + HOLD_AFTER_REST_S:
            break
        if sim.ball_position()[2] < ball.radius + 0.005 and sim.ball_velocity()[2] > -0.1:
            break  # on the floor
    held = _held(sim, hand_bodies, floor_geom, ball_geom)
    closed = controller.t_close_s is not None
    rested = (
        controller.t_rest_s is not None
        and data.time >= controller.t_rest_s + HOLD_AFTER_REST_S - 2 * sim.dt_s
    )
    success = bool(held and closed and rested)
    if success:
        reason = ""
    elif catch_ratio > 1.0:
        reason = "infeasible"
    elif controller.failure:
        reason = "mapping"
    elif touched_other_first:
        reason = "hit before the catch"
    elif not touched_hand:
        reason = "missed"
    elif closed and controller.t_rest_s is not None:
        reason = "dropped from the hand"
    else:
        reason = "bounced off"
    return ThrowRecord(
        name=throw.name,
        success=success,
        reason=reason,
        t0_s=_num(controller.t0_s),
        t_catch_s=_num(controller.t_catch_s),
        pos_error_m=pos_err,
        rel_speed_mps=rel_speed,
        contact_speed_mps=contact_speed,
        peak_tau_ratio=peak_tau.round(4).tolist(),
        peak_qd_ratio=peak_qd.round(4).tolist(),
        cost=float(np.mean(cost_terms)) if cost_terms else nan,
        tracking_error_rad=tracking,
        catch_speed_ratio=catch_ratio,
        joint_limit_margin_rad=float(margin),
        est_pos_error_m=est_pos_err,
        est_vel_error_mps=est_vel_err,
    )


def _unreachable(name: str) -> ThrowRecord:
    nan = float("nan")
    return ThrowRecord(
        name,
        False,
        "unreachable",
        nan,
        nan,
        nan,
        nan,
        nan,
        [nan] * 4,
        [nan] * 4,
        nan,
        nan,
        nan,
        nan,
    )


def make_pipeline(
    sim, vision: str, vision_config=None, estimator_config=None, ball: BallParams = DEFAULT_BALL
):
    """Cameras of ``sim`` in mode ``vision`` feeding a ball estimator."""
    from catchmap.estimate import BallEstimator, EstimatorConfig, VisionPipeline
    from catchmap.vision import StereoVision, VisionConfig

    cameras = StereoVision(sim, vision_config or VisionConfig(), mode=vision)
    return VisionPipeline(cameras, BallEstimator(estimator_config or EstimatorConfig(), ball))


def _num(x) -> float:
    return float("nan") if x is None else float(x)


def _body_velocity(sim, body: int) -> np.ndarray:
    """World velocity of a body's origin [m/s], from MuJoCo's point Jacobian."""
    import mujoco

    jacp = np.zeros((3, sim.model.nv))
    mujoco.mj_jac(sim.model, sim.data, jacp, None, sim.data.xpos[body], body)
    return jacp @ sim.data.qvel


def _held(sim, hand_bodies, floor_geom, ball_geom) -> bool:
    on_hand = on_floor = False
    for c in sim.data.contact[: sim.data.ncon]:
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        if ball_geom not in (g1, g2):
            continue
        other = g2 if g1 == ball_geom else g1
        on_floor |= other == floor_geom
        on_hand |= int(sim.model.geom_bodyid[other]) in hand_bodies
    near = np.linalg.norm(sim.data.xpos[sim.index.catch_body] - sim.ball_position()) < 0.12
    return on_hand and near and not on_floor


def record_dict(record: ThrowRecord) -> dict:
    """A record as plain JSON values (NaN as None)."""
    out = asdict(record)
    for key, value in out.items():
        if isinstance(value, float) and np.isnan(value):
            out[key] = None
    return out


@dataclass(frozen=True)
class Summary:
    """Monte Carlo figures over a set of throws (JSON-ready via :meth:`as_dict`)."""

    n: int
    success_rate: float
    success_ci95: tuple[float, float]
    miss_reasons: dict
    pos_error_m: dict
    rel_speed_mps: dict
    contact_speed_mps: dict
    estimate_pos_error_m: dict
    estimate_vel_error_mps: dict
    peak_tau_ratio_max: list
    peak_qd_ratio_max: list
    seconds: float
    throws_per_second: float

    def as_dict(self) -> dict:
        return asdict(self)

    def table(self) -> str:
        """The summary as a small text table."""
        lo, hi = self.success_ci95

        def stats(d, unit, scale=1.0):
            if d["median"] is None:
                return "-"
            return (
                f"median {d['median'] * scale:.1f} {unit}, 95th pct {d['p95'] * scale:.1f} {unit}"
            )

        rows = [
            ("throws", f"{self.n}"),
            ("success", f"{self.success_rate:.1%}  (95% CI {lo:.1%} - {hi:.1%})"),
            ("hand-ball error at catch", stats(self.pos_error_m, "mm", 1e3)),
            ("relative speed at catch", stats(self.rel_speed_mps, "m/s")),
            ("speed at first hand contact", stats(self.contact_speed_mps, "m/s")),
            ("estimate error at catch", stats(self.estimate_pos_error_m, "mm", 1e3)),
            ("estimate speed error at catch", stats(self.estimate_vel_error_mps, "m/s")),
            (
                "peak |tau|/tau_max per joint",
                ", ".join(f"{v:.2f}" for v in self.peak_tau_ratio_max),
            ),
            ("peak |qd|/qd_max per joint", ", ".join(f"{v:.2f}" for v in self.peak_qd_ratio_max)),
            ("misses", ", ".join(f"{k}: {v}" for k, v in self.miss_reasons.items()) or "none"),
            ("throughput", f"{self.throws_per_second:.2f} throws/s ({self.seconds:.0f} s)"),
        ]
        width = max(len(k) for k, _ in rows)
        return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% confidence interval of a success rate (Wilson score)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z**2 / n
    centre = (p + z**2 / (2 * n)) / denom
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / denom
    return (float(max(0.0, centre - half)), float(min(1.0, centre + half)))


def summarize(records: list[ThrowRecord], seconds: float) -> Summary:
    """Success rate, its interval, error statistics and miss reasons."""
    from collections import Counter

    def stats(values):
        v = np.array([x for x in values if np.isfinite(x)])
        if len(v) == 0:
            return {"median": None, "p95": None, "n": 0}
        return {"median": float(np.median(v)), "p95": float(np.percentile(v, 95)), "n": len(v)}

    caught = [r for r in records if r.success]
    peaks = [r for r in records if np.all(np.isfinite(r.peak_tau_ratio))]
    return Summary(
        n=len(records),
        success_rate=len(caught) / max(len(records), 1),
        success_ci95=wilson_interval(len(caught), len(records)),
        miss_reasons=dict(Counter(r.reason for r in records if not r.success)),
        pos_error_m=stats(r.pos_error_m for r in records),
        rel_speed_mps=stats(r.rel_speed_mps for r in records),
        contact_speed_mps=stats(r.contact_speed_mps for r in records),
        estimate_pos_error_m=stats(r.est_pos_error_m for r in records),
        estimate_vel_error_mps=stats(r.est_vel_error_mps for r in records),
        peak_tau_ratio_max=np.max([r.peak_tau_ratio for r in peaks], axis=0).round(3).tolist()
        if peaks
        else [],
        peak_qd_ratio_max=np.max([r.peak_qd_ratio for r in peaks], axis=0).round(3).tolist()
        if peaks
        else [],
        seconds=seconds,
        throws_per_second=len(records) / seconds if seconds > 0 else float("nan"),
    )


_WORKER: dict = {}


def _init_worker(
    profile: str, mapping_path, vision="ideal", vision_config=None, estimator_config=None
) -> None:
    from catchmap.mapping_file import load_default_mapping, load_mapping
    from catchmap.sim import Simulation

    robot = Robot(profile)
    learned = load_mapping(mapping_path, robot) if mapping_path else load_default_mapping(robot)
    _WORKER["controller"] = CatchController(robot, learned)
    _WORKER["sim"] = Simulation(profile)
    _WORKER["vision"] = vision
    _WORKER["pipeline"] = (
        None
        if vision == "ideal"
        else make_pipeline(_WORKER["sim"], vision, vision_config, estimator_config)
    )


def _run_one(throw: Throw) -> ThrowRecord:
    return run_throw(
        throw,
        controller=_WORKER["controller"],
        sim=_WORKER["sim"],
        vision=_WORKER["vision"],
        pipeline=_WORKER["pipeline"],
    )


def evaluate_many(
    throws: list[Throw],
    profile: str = "highspeed",
    mapping_path=None,
    workers: int = 1,
    progress: bool = False,
    vision: str = "ideal",
    vision_config=None,
    estimator_config=None,
) -> tuple[list[ThrowRecord], Summary]:
    """Run every throw (in parallel over ``workers`` processes) and summarize."""
    import time

    start = time.perf_counter()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(throws), desc="throws", unit="throw")
    records: list[ThrowRecord] = []
    if workers <= 1:
        _init_worker(profile, mapping_path, vision, vision_config, estimator_config)
        for throw in throws:
            records.append(_run_one(throw))
            if bar is not None:
                bar.update(1)
    else:
        import multiprocessing as mp

        context = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
        with context.Pool(
            workers,
            initializer=_init_worker,
            initargs=(profile, mapping_path, vision, vision_config, estimator_config),
        ) as pool:
            for record in pool.imap(_run_one, throws, chunksize=4):
                records.append(record)
                if bar is not None:
                    bar.update(1)
    if bar is not None:
        bar.close()
    return records, summarize(records, time.perf_counter() - start)
