"""Predict-then-plan as the field builds it (issue 28): ``intercept`` and its oracle.

The strongest rival this arm allows (DESIGN §6, "a fair rival"), after Bäuml et al.
(2010), Kim & Billard (2014) and Lampariello et al. (2011), behind the same
:class:`catchmap.control.types.Controller` protocol, with the same sensors, limits, limit
shield, servo, hand, follow-through, brake and guard as the direct mapping
(:class:`catchmap.control.direct.CatchController`, whose settings it takes unchanged).

Every cycle, from the ball state it is given:

1. **Predict** the flight with the estimator's own model (the nominal ball: gravity and
   quadratic drag; :class:`catchmap.ball.flight.FlightPredictor`, the simulation's own
   integrator) for ``HORIZON_S``, a sample every ``PREDICT_STEP_S``.
2. **Where and when:** every predicted sample is a candidate intercept. Its catch pose is
   the arm's inverse kinematics there (:class:`ElbowReach`, closed form, the unmapped
   joints at their nominal values, as the direct mapping holds them), its joint velocity
   ``J⁻¹ v`` scaled down uniformly as far as the speed limits ask (a velocity match as far
   as the arm can; where that is late, the least match the hand holds, if sooner). It is
   kept where the pose is inside the limits, the relative speed left is at most the
   speed the hand holds (``HOLD_SPEED_MPS``, tuned), the ball does not come at the
   back of the palm (within ``PALM_ANGLE_RAD`` of the palm's normal reversed: with J3
   held the pose fixes the palm; the direct mapping's catches come at 87–88°), and
   the follow-through has room (its line to rest stays
   reachable, inside the limits and within the speed limits). Its time margin is
   ``t_k − now − T_k``, with ``T_k`` the time-optimal duration to its catch state at the
   highest effort (Ruckig, jerk-limited). Chosen: among those with at least ``MARGIN_S``
   of margin, the one whose catch needs the least joint speed (as a share of the limits:
   the most left for tracking and the follow-through), then the most margin; where none
   has that margin, the most (the least late): always the best reachable intercept, no
   give-up timer while a plan is due (the catch is given up when the predicted flight
   has left the reach, no plan due, for ``lost_ball_s``). Late, a plan arrives as soon
   as its torque allows. Where no new plan is on time, the plan under way is kept while
   it is (while the flight predicted now passes its point at its time, within
   ``CAGE_M``).
3. **How to move:** a Ruckig trajectory from the *measured* joints (and the plan's
   acceleration) to the catch state, arriving at ``t_k``. Its acceleration limits: the
   least share (:data:`EFFORTS`) of what each joint's own torque gives it against gravity
   (up to ``(τ_max − g)/M_ii``, down to ``(τ_max + g)/M_ii``) whose plan arrives on time
   *and* whose inverse dynamics along the whole plan (every phase's end exactly and
   ``PLAN_SAMPLES`` more instants; the full rigid-body dynamics, one compiled call) stay
   within ``PLAN_TORQUE_SHARE`` of the torque limits, the rest left to the servo's
   feedback. A plan over the share on some joints, one way, is made again with that way's
   accelerations of those joints scaled by share / torque (up to ``CORRECTIONS`` times a
   level): each joint's torque is used, not one share for all. A candidate no level plans
   for is not taken; the next is tried.
4. **Track** it with the computed-torque servo; the hand closes on the planned catch time
   (the shared closing lead); the catch is declared when the ball, as seen, reaches the
   palm (the shared on-palm rule) or at the planned time with the ball within ``CAGE_M``
   of the catch point; then the shared follow-through.

``intercept-oracle`` is the same controller fed the true flight instead of the estimator
(:meth:`InterceptController.observe_flight`, called by
:func:`catchmap.evaluation.episode.simulate`): no estimation or prediction error, meant as
the upper bound of predict-then-plan on this arm (measured, it is not one on every family:
the same planner given the truth chooses differently, not always better; docs, Rivals). It
is an analysis controller, not one a robot can run: it reads the simulator's truth.
"""

from __future__ import annotations

import math
from itertools import chain
from typing import NamedTuple

import numpy as np

from catchmap.arm.robot import Q_READY, Robot
from catchmap.ball.flight import FlightPredictor, FlightStates
from catchmap.ball.params import DEFAULT_BALL, BallParams
from catchmap.control.direct import ControllerConfig
from catchmap.control.predictive import PredictiveController
from catchmap.control.types import BallState
from catchmap.errors import InvalidParameter
from catchmap.mapping.fast import BatchDynamics
from catchmap.mapping.learned import LearnedMapping
from catchmap.mapping.linearized import wrapped
from catchmap.mapping.mapping import Mapping

# The flight is predicted this far ahead [s], a sample every PREDICT_STEP_S [s] (RK4 with
# four substeps: 1 ms, the simulation's own step).
HORIZON_S = 0.6
PREDICT_STEP_S = 4e-3
# Shares of each joint's own torque-limited accelerations against gravity (in the pose the
# plan starts from) a plan tries, least first; each plan is checked by inverse dynamics.
EFFORTS = (0.2, 0.3, 0.45, 0.6, 0.8, 1.0)
# A plan's inverse-dynamics torque stays within this share of the limits at the end of
# every phase of its joints' profiles (their accelerations are piecewise linear) and at
# PLAN_SAMPLES + 1 instants along it; sampled 400 times along each of 1,727 plans, the
# largest was 0.0007 over the share (scripts/experiments/plan_torque_dense.py). What is
# left is the servo's feedback: 0.9 left
# almost every plan late on paper throws (a velocity-matched catch on this arm needs all
# of J2's torque; the direct mapping's peaks reach 1.0 too). Tuned with HOLD_SPEED_MPS
# (below).
PLAN_TORQUE_SHARE = 0.98
PLAN_SAMPLES = 8
# A plan over the share on some joints is made again with those joints' accelerations
# scaled by share / torque, the others' kept, at most this many times an effort level.
CORRECTIONS = 4
# The relative speed at the catch the hand is taken to hold [m/s]: a candidate whose
# velocity match, scaled to the speed limits, leaves more is not taken. (The judge calls a
# first contact under 1.5 m/s velocity-matched; faster ones are impacts the fingers cage.)
# Tuned with PLAN_TORQUE_SHARE by scripts/experiments/tune_intercept.py (paper, late and
# deflect throws, 20 each; 2026-12-18; every pair and rate in docs/tuning/intercept.json):
# on training seed 1001, 1.5 m/s caught at most 0.600; 3 m/s 0.650, 0.733, 0.750 and
# 5 m/s 0.633, 0.733, 0.733 at shares 0.95, 0.98, 0.995; on validation seed 2001,
# (3, 0.98) 0.667 against (3, 0.995) 0.650.
HOLD_SPEED_MPS = 3.0
# Joint speeds of a catch state stay under this share of the limits (the shield's room).
CATCH_SPEED_SHARE = 0.95
# The ball's velocity is within this of the palm's normal, reversed [rad]: not at the back
# of the palm (the direct mapping's catches come at 87-88 degrees).
PALM_ANGLE_RAD = math.radians(95.0)
# At the planned catch time, a ball within this of the catch point is in the hand [m] (the
# ball's radius and the fingers' reach around it).
CAGE_M = 0.05
# Joint velocities are central differences of the closed-form reach over this [s].
RATE_STEP_S = 1e-4
# The intercept is re-chosen and re-planned this often [s] (0: every cycle).
REPLAN_S = 0.0
# How many candidates, best first, a re-plan tries to plan for.
TRIES = 30
# Where along the follow-through's line (shares of its length) its room is checked.
FOLLOW_POINTS = (0.0, 0.25, 0.5, 0.75, 1.0)
# Candidates sooner than this are not planned for [s].
MIN_LEAD_S = 4e-3
# The criterion: among intercepts with at least MARGIN_S of time margin, the one whose
# catch needs the least joint speed (its largest share of a limit, in steps of
# SPEED_STEP), then the most margin; where none has MARGIN_S, the most margin [s], [-].
MARGIN_S = 0.0
SPEED_STEP = 0.05
# The chosen intercept changes only for one with this much more time margin [s].
HYSTERESIS_S = 2e-3


class Candidates(NamedTuple):
    """The intercepts the arm can take on a flight, soonest first, one row each: t_s [s]
    (n,), p [m] and v [m/s] (n, 3), the catch pose [rad] (n, nq), the closest velocity
    match the speed limits allow [rad/s] (n, nq), its largest share of a speed limit (n,),
    the least match the hand holds [rad/s] (n, nq)."""

    t_s: np.ndarray
    p: np.ndarray
    v: np.ndarray
    pose: np.ndarray
    closest: np.ndarray
    share: np.ndarray
    least: np.ndarray


class ElbowReach:
    """The arm's inverse kinematics of the catch point in closed form, vectorized, on the
    near side: for an arm whose first two mapped joints' axes cross at the shoulder (the
    direct mapping's :class:`catchmap.mapping.linearized.NearSideInverse`), with the
    unmapped joints at their nominal values, ``l(q) = o + R₁(q₁) R₂(q₂) f(q_e)`` where the
    elbow turns ``f`` on a circle: ``|f(q_e)|² = A + B cos q_e + C sin q_e``, so q_e follows
    from the distance to the shoulder (the root on q_α's side of the longest reach), and q₁,
    q₂ turn the arm's plane to the point and tilt ``f`` onto it, as ``NearSideInverse``
    does for the linearized kinematics.

    Args:
        mapping: the direct mapping (its structure and arm).
    """

    def __init__(self, mapping: Mapping) -> None:
        near, spec, robot = mapping.near_side, mapping.spec, mapping.robot
        if not near.available:
            raise InvalidParameter(
                "intercept needs the shoulder's axes to cross (closed-form reach); "
                "this arm's mapping has none"
            )
        self.robot, self.spec, self.near = robot, spec, near
        self.slots = near.slots  # the mapped slots of (q1, q2, q_e)
        self.mapped = np.array(spec.mapped)

        def f(angle):
            q = np.array(spec.q_nominal, dtype=float)
            q[list(spec.mapped)] = 0.0
            q[spec.elbow] = angle
            origin, axes = robot.catch_pose(q)
            return origin - near.o, axes[:, 2]

        (p0, n0), (p90, n90), (p180, n180) = f(0.0), f(np.pi / 2), f(np.pi)
        # f(θ) = m + P cos θ + Q sin θ (a point turned about the elbow's axis), the palm's
        # normal likewise.
        self.m, self.P = 0.5 * (p0 + p180), 0.5 * (p0 - p180)
        self.Q = p90 - self.m
        self.mn, self.Pn = 0.5 * (n0 + n180), 0.5 * (n0 - n180)
        self.Qn = n90 - self.mn
        self.A = self.m @ self.m + self.P @ self.P
        self.B, self.C = 2.0 * self.m @ self.P, 2.0 * self.m @ self.Q
        self.R = math.hypot(self.B, self.C)
        self.peak = math.atan2(self.C, self.B)  # the elbow angle of the longest reach
        self.side = 1.0 if wrapped(spec.q_alpha - self.peak) >= 0.0 else -1.0
        self.r_max = math.sqrt(self.A + self.R)
        self.r_min = math.sqrt(max(self.A - self.R, 0.0))

    def solve(self, p: np.ndarray, normals: int | None = None):
        """Catch poses for points ``p`` [m], shape (n, 3): (q over the mapped joints [rad],
        shape (n, 3); the palm's normal at the first ``normals`` points (default: all),
        shape (normals, 3); reachable, shape (n,))."""
        near = self.near
        d = p - near.o
        dist2 = np.einsum("ij,ij->i", d, d)
        cos_arg = (dist2 - self.A) / self.R
        ok = np.abs(cos_arg) <= 1.0
        theta = self.peak + self.side * np.arccos(np.clip(cos_arg, -1.0, 1.0))
        c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
        q1, q2 = near.turn(d, self.m + self.P * c + self.Q * s)
        q = np.empty((len(p), 3))
        q[:, self.slots[0]] = wrapped(q1)
        q[:, self.slots[1]] = wrapped(q2)
        q[:, self.slots[2]] = theta
        # The normal turned as the arm is: q2 about a2, then q1 about a1.
        k = len(p) if normals is None else normals
        if k == 0:
            return q, np.empty((0, 3)), ok
        n0 = self.mn + self.Pn[None, :] * c[:k] + self.Qn[None, :] * s[:k]
        normal = _rotated(_rotated(n0, near.a2, q2[:k]), near.a1, q1[:k])
        return q, normal, ok


def _instants(robot: Robot) -> int:
    """How many instants of a plan are checked at most: the ends of every joint's seven
    phases and two of its brake, and PLAN_SAMPLES + 1 more."""
    return 9 * robot.nq + PLAN_SAMPLES + 1


def _rotated(v: np.ndarray, axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rows of ``v`` turned about the unit ``axis`` by ``angle`` (one per row), Rodrigues."""
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    x, y, z = axis
    turned = v @ np.array([[0.0, z, -y], [-z, 0.0, x], [y, -x, 0.0]])  # axis × each row
    return v * c + turned * s + np.outer(v @ axis, axis) * (1.0 - c)


class InterceptController(PredictiveController):
    """Predict-then-plan with a free intercept (see the module's docstring); a
    :class:`catchmap.control.types.Controller`.

    Args:
        robot, learned, config, q_ready, dt_s: as :class:`CatchController` (``learned``
            gives the arm's structure only: its α is not used); ``config`` is the direct
            controller's, hand included.
        ball: the ball model the flight is predicted with.
        hold_speed_mps: the relative speed at the catch the hand is taken to hold [m/s].
        plan_torque_share: a plan's inverse-dynamics torques stay within this share of the
            torque limits (0 < share <= 1).
        replan_s: re-choose and re-plan at most this often [s] (0: every cycle); between,
            the arm follows the plan, a function of time.

    Attributes (for inspection): ``intercept`` (the chosen (t [s], p [m], v [m/s]) or
    None), ``effort`` (the plan's level of :data:`EFFORTS`, before any correction),
    ``replans``, ``candidates`` (how many were reachable last cycle).
    """

    def __init__(
        self,
        robot: Robot,
        learned: LearnedMapping,
        config: ControllerConfig | None = None,
        ball: BallParams = DEFAULT_BALL,
        hold_speed_mps: float = HOLD_SPEED_MPS,
        plan_torque_share: float = PLAN_TORQUE_SHARE,
        replan_s: float = REPLAN_S,
        q_ready: np.ndarray = Q_READY,
        dt_s: float = 1e-3,
    ) -> None:
        super().__init__(
            robot,
            learned,
            config or ControllerConfig(),
            replan_s=replan_s,
            ball=ball,
            q_ready=q_ready,
            dt_s=dt_s,
        )
        if not (math.isfinite(hold_speed_mps) and hold_speed_mps >= 0.0):
            raise InvalidParameter(f"hold_speed_mps must be a speed >= 0, got {hold_speed_mps}")
        self.hold_speed_mps = float(hold_speed_mps)
        if not (math.isfinite(plan_torque_share) and 0.0 < plan_torque_share <= 1.0):
            raise InvalidParameter(
                f"plan_torque_share must be a share in (0, 1], got {plan_torque_share}"
            )
        self.plan_torque_share = float(plan_torque_share)
        self.reach = ElbowReach(self.mapping)
        self._dynamics = BatchDynamics(robot, _instants(robot))
        self.predictor = FlightPredictor(ball, round(HORIZON_S / PREDICT_STEP_S), PREDICT_STEP_S)
        self._speed_limit = CATCH_SPEED_SHARE * robot.qd_max[self.reach.mapped]
        cfg = self.config
        # The follow-through's stopping distance at speed v is about v²/(2 decel).
        self._stop_per_speed2 = 0.5 / cfg.follow_decel

    def reset(self) -> None:
        """Back to waiting, before a new throw."""
        super().reset()
        self.intercept = None
        self.candidates = 0
        self._t_seen_reach = None
        self._ahead = None

    # --- the flight ----------------------------------------------------------------------

    def _ball(self, time_s: float, ball: BallState | None) -> BallState | None:
        """The ball this controller uses: the one it is given."""
        return ball

    def _flight_ahead(self, time_s: float, ball: BallState):
        """The flight ahead: (times [s], positions [m], velocities [m/s]), shape (n,),
        (n, 3), (n, 3)."""
        states = self.predictor.predict(ball.p, ball.v)
        times = ball.t_s + PREDICT_STEP_S * np.arange(len(states))
        return times, states[:, 0:3], states[:, 3:6]

    # --- where and when ------------------------------------------------------------------

    def _candidates(self, time_s: float, ball: BallState) -> Candidates | None:
        """The intercepts the arm can take on the flight ahead, soonest first; None: none."""
        t, p, v = self._ahead = self._flight_ahead(time_s, ball)
        reach = self.reach
        r2 = np.einsum("ij,ij->i", p - reach.near.o, p - reach.near.o)
        # Ahead, in reach, and before the ball's closest approach to the shoulder.
        coming = np.append(r2[1:] < r2[:-1], False)
        rows = np.flatnonzero((t >= time_s + MIN_LEAD_S) & (r2 <= reach.r_max**2) & coming)
        if len(rows) == 0:
            return None
        t, p, v = t[rows], p[rows], v[rows]
        speed = np.linalg.norm(v, axis=1)
        q, qd_map, good, normal = self._poses(p, v, normals=True)
        facing = -np.einsum("ij,ij->i", normal, v) >= math.cos(PALM_ANGLE_RAD) * speed
        # The closest velocity match the speed limits allow (J⁻¹ v scaled down uniformly),
        # and the least one the hand holds (scaled so that hold_speed_mps is left).
        scale = np.minimum(
            1.0, 1.0 / np.maximum(np.max(np.abs(qd_map) / self._speed_limit, 1), 1e-12)
        )
        held = np.minimum(scale, np.maximum(0.0, 1.0 - self.hold_speed_mps / speed))
        keep = np.flatnonzero(good & facing & ((1.0 - scale) * speed <= self.hold_speed_mps))
        if len(keep):
            keep = keep[self._room(p[keep], v[keep], speed[keep])]
        if len(keep) == 0:
            return None
        mapped, k = self.reach.mapped, len(keep)
        pose = np.tile(np.asarray(self.mapping.spec.q_nominal, dtype=float), (k, 1))
        closest, least = np.zeros((k, self.robot.nq)), np.zeros((k, self.robot.nq))
        pose[:, mapped] = q[keep]
        closest[:, mapped] = scale[keep, None] * qd_map[keep]
        least[:, mapped] = held[keep, None] * qd_map[keep]
        share = np.max(np.abs(closest) / self.robot.qd_max, axis=1)
        return Candidates(t[keep], p[keep], v[keep], pose, closest, share, least)

    def _poses(self, p, v, normals=False):
        """The catch poses at points ``p`` [m] met at velocities ``v`` [m/s], shape (n, 3):
        (q over the mapped joints [rad], their rates [rad/s] (central differences), whether
        each is reachable and inside the limits, the palm's normals (if ``normals``))."""
        n, h = len(p), RATE_STEP_S
        q, normal, ok = self.reach.solve(
            np.concatenate([p, p + h * v, p - h * v]), n if normals else 0
        )
        rate = wrapped(q[n : 2 * n] - q[2 * n :]) / (2.0 * h)
        mapped = self.reach.mapped
        low, high = self.shield.low[mapped], self.shield.high[mapped]
        q = q[:n]
        good = ok[:n] & ok[n : 2 * n] & ok[2 * n :] & np.all((q >= low) & (q <= high), 1)
        return q, rate, good, normal

    def _room(self, p, v, speed) -> np.ndarray:
        """Whether the follow-through from each catch at ``p`` [m], ``v`` [m/s] has room: its
        line to rest (``speed``²/(2 decel) long) stays reachable, inside the limits and
        within the speed limits at ``FOLLOW_POINTS``; shape (n,)."""
        u = v / np.maximum(speed, 1e-12)[:, None]
        stop = speed * speed * self._stop_per_speed2
        x = np.concatenate([p + u * (f * stop)[:, None] for f in FOLLOW_POINTS])
        w = np.concatenate([u * (speed * math.sqrt(1.0 - f))[:, None] for f in FOLLOW_POINTS])
        _, rate, good, _ = self._poses(x, w)
        fast = np.all(np.abs(rate) <= self.robot.qd_max[self.reach.mapped], axis=1)
        return np.all((good & fast).reshape(len(FOLLOW_POINTS), len(p)), axis=0)

    # --- the plan ------------------------------------------------------------------------

    def _start(self, time_s, ball, q, qd) -> None:
        n = self.robot.nq
        if getattr(self, "_otg", None) is None:
            self._ruckig()
        ball = self._ball(time_s, ball)
        if not self._replan(time_s, ball, (*self._measured(q, qd), np.zeros(n))):
            return  # nothing reachable on this flight yet: wait, and look again
        self.t0_s = self._t_ball = time_s
        self.phase = "track"

    def _ruckig(self) -> None:
        """Ruckig's objects, built once (and again in a copy, which has none)."""
        import ruckig

        n = self.robot.nq
        self._otg = ruckig.Ruckig(n)
        self._inp = inp = ruckig.InputParameter(n)
        self._new_trajectory = lambda: ruckig.Trajectory(n)
        self._ok = (ruckig.Result.Working, ruckig.Result.Finished)
        inp.max_velocity, inp.max_jerk = self._limits
        inp.target_acceleration = [0.0] * n

    def __getstate__(self) -> dict:
        """As :class:`PredictiveController`'s, less the compiled dynamics (built again)."""
        state = super().__getstate__()
        state.pop("_dynamics", None)
        state["_otg"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        super().__setstate__(state)
        self._dynamics = BatchDynamics(self.robot, _instants(self.robot))

    def _replan(self, time_s, ball, state) -> bool:
        """Choose the intercept on the flight predicted from ``ball`` and plan to it from
        ``state`` (q, q̇, q̈); returns whether a plan stands."""
        self._t_plan = time_s
        candidates = self._candidates(time_s, ball)
        self.candidates = 0 if candidates is None else len(candidates.t_s)
        if candidates is None:
            return self._trajectory is not None
        inp = self._inp
        inp.current_position, inp.current_velocity, inp.current_acceleration = (
            list(x) for x in state
        )
        self._levels = self._acceleration_levels(state[0])
        self._set_accelerations(*self._levels[-1][1:])
        inp.minimum_duration = None
        margins = self._margins(time_s, candidates)
        if max(margins) < 0.0 and not self._on_time(time_s, self._ahead[:2]):
            # Late with every closest velocity match: with the least one the hand holds?
            for k, t_k in enumerate(candidates.t_s.tolist()):
                held = candidates.least[k]
                margin_held = t_k - time_s - self._fastest(candidates.pose[k], held)
                if margin_held > margins[k]:
                    candidates.closest[k] = held
                    candidates.share[k] = float(np.max(np.abs(held) / self.robot.qd_max))
                    margins[k] = margin_held
        keys = []
        chosen = math.nan if self.intercept is None else self.intercept[0]
        for t_k, share, margin in zip(
            candidates.t_s.tolist(), candidates.share.tolist(), margins, strict=True
        ):
            ranked = margin
            if abs(t_k - chosen) < PREDICT_STEP_S / 2:
                ranked += HYSTERESIS_S  # the current choice, unless clearly beaten
            late = ranked < MARGIN_S
            keys.append((late, 0 if late else round(share / SPEED_STEP), -ranked))
        for k in sorted(range(len(keys)), key=keys.__getitem__)[:TRIES]:
            margin = margins[k]
            if not math.isfinite(margin):
                break
            if margin < 0.0 and self._on_time(time_s, self._ahead[:2]):
                return True  # the plan under way still arrives on time: better than late
            if self._plan_to(time_s, candidates, k, on_time=margin >= 0.0):
                return True
        return self._trajectory is not None

    def _margins(self, time_s, candidates) -> list[float]:
        """Each candidate's time margin with the input's accelerations [s]."""
        return [
            t_k - time_s - self._fastest(q_k, qd_k)
            for t_k, q_k, qd_k in zip(
                candidates.t_s.tolist(), candidates.pose, candidates.closest, strict=True
            )
        ]

    def _acceleration_levels(self, q) -> list:
        """The acceleration limits a plan tries, least first: (effort, up, down [rad/s²],
        each ≥ 0) each, shares (:data:`EFFORTS`) of what each joint's own torque gives it in
        pose ``q`` against gravity: up to (τ_max − g) / M_ii, down to (τ_max + g) / M_ii (at
        least a tenth of τ_max / M_ii either way)."""
        robot = self.robot
        diagonal, gravity, tau = np.diag(robot.mass_matrix(q)), robot.gravity(q), robot.tau_max
        up = np.maximum(tau - gravity, 0.1 * tau) / diagonal
        down = np.maximum(tau + gravity, 0.1 * tau) / diagonal
        return [(e, e * up, e * down) for e in EFFORTS]

    def _set_accelerations(self, up, down) -> None:
        """The input's acceleration limits: ``up`` and ``down`` [rad/s²] (magnitudes)."""
        self._inp.max_acceleration = list(up)
        self._inp.min_acceleration = list(-down)

    def _fastest(self, q_k, qd_k) -> float:
        """The time-optimal duration from the input's state to (q_k, q̇_k) at the highest
        effort [s] (inf where Ruckig finds none)."""
        inp = self._inp
        inp.target_position, inp.target_velocity = list(q_k), list(qd_k)
        trajectory, status = self._calculate(inp)
        return trajectory.duration if status in self._ok else math.inf

    def _on_time(self, time_s: float, flight) -> bool:
        """Whether the plan under way is still due at its intercept, not after it, and the
        ``flight`` predicted now ((times [s], positions [m])) passes there at its time
        (within ``CAGE_M``, interpolated): a plan is not kept for a ball that no longer
        comes."""
        if self._trajectory is None or self.intercept is None:
            return False
        t_int, p_int = self.intercept[0], self.intercept[1]
        end = self._t_start + self._trajectory.duration
        if not (time_s < t_int and end <= t_int + self.dt_s):
            return False
        t, p = flight
        if len(t) == 0 or not t[0] <= t_int <= t[-1]:
            return False
        there = np.array([np.interp(t_int, t, p[:, i]) for i in range(3)])
        return float(np.linalg.norm(there - p_int)) <= CAGE_M

    def _plan_to(self, time_s, candidates: Candidates, k: int, on_time: bool) -> bool:
        """Plan to candidate ``k``: on time, with the least effort that arrives at its time
        with its inverse dynamics within ``plan_torque_share`` of the torque limits; late,
        as soon as it can within them. Returns whether it planned."""
        t_k, p_k, v_k = float(candidates.t_s[k]), candidates.p[k], candidates.v[k]
        q_k, qd_k = candidates.pose[k], candidates.closest[k]
        inp = self._inp
        inp.target_position, inp.target_velocity = list(q_k), list(qd_k)
        inp.minimum_duration = t_k - time_s if on_time else None
        levels = self._levels if on_time else self._levels[::-1]
        best = None
        share = self.plan_torque_share
        for effort, up, down in levels:
            for _ in range(CORRECTIONS + 1):
                self._set_accelerations(up, down)
                trajectory, status = self._calculate(inp)
                if status not in self._ok:
                    break
                if on_time and time_s + trajectory.duration > t_k + self.dt_s:
                    break
                above, below = self._torque_shares(trajectory)
                if max(above.max(), below.max()) <= share:
                    best = (trajectory, effort)
                    break
                # Over on some joints, one way: that way's accelerations scaled down.
                up = up * np.minimum(1.0, share / np.maximum(above, 1e-12))
                down = down * np.minimum(1.0, share / np.maximum(below, 1e-12))
            if best is not None:
                break
        if best is None:
            return False
        self._trajectory, self._t_start = best[0], time_s
        self.intercept = (t_k, p_k.copy(), v_k.copy())
        self.effort, self.replans = best[1], self.replans + 1
        return True

    def _torque_shares(self, trajectory):
        """The plan's largest inverse-dynamics torque each way, positive and negative, as a
        share of each joint's limit (two arrays, shape (nq,), ≥ 0), at the instants its
        accelerations peak (the end of every phase of every joint's profile, its brake's
        included: Ruckig's accelerations are piecewise linear) and at ``PLAN_SAMPLES + 1``
        instants along it, evaluated together in one compiled call
        (:class:`BatchDynamics`)."""
        duration, batch = trajectory.duration, self._dynamics
        # Every phase's end exactly (a phase of jerk changes the acceleration by 10% in
        # 50 µs: rounded to 0.1 ms, a peak was missed by 5% of the limit), each instant once.
        times = [duration * j / PLAN_SAMPLES for j in range(PLAN_SAMPLES + 1)]
        for profile in trajectory.profiles[0]:
            t = 0.0
            for phase in (*profile.brake.t, *profile.t):
                t += phase
                times.append(min(t, duration))
        times.sort()
        rows = [t for t, before in zip(times, [-1.0, *times], strict=False) if t - before > 1e-9]
        k, n = len(rows), self.robot.nq
        flat = chain.from_iterable(chain.from_iterable(trajectory.at_time(t)[:3] for t in rows))
        states = np.fromiter(flat, float, 3 * n * k).reshape(k, 3, n)
        batch.q[:k], batch.qd[:k], batch.qdd[:k] = states[:, 0], states[:, 1], states[:, 2]
        batch.q[k:], batch.qd[k:], batch.qdd[k:] = states[0, 0], states[0, 1], states[0, 2]
        tau = batch() / self.robot.tau_max
        return np.maximum(np.max(tau, axis=0), 0.0), np.maximum(-np.min(tau, axis=0), 0.0)

    def _plan_start(self, time_s, q, qd):
        """Where a re-plan starts: the measured joints, with the plan's acceleration now
        (scaled to the torque limits there). Continuing from the plan's own state while the
        arm tracked it within 0.02 rad (with efforts never lowered) was tried and not kept:
        38 of 40 paper throws against 37, 12 of 20 deflected against 14 (dev seeds 3001, 7)."""
        q_m, qd_m = self._measured(q, qd)
        return q_m, qd_m, self._start_acceleration(q_m, qd_m, self._sample(time_s)[2])

    def _start_acceleration(self, q, qd, qdd) -> np.ndarray:
        """The acceleration a plan starts from: the last plan's, scaled down where the arm's
        measured state would need more than ``plan_torque_share`` of a torque limit for it
        (the plan's start is then within the limits too)."""
        zero = np.zeros(self.robot.nq)
        bias = self.robot.inverse_dynamics(q, qd, zero)
        inertial = self.robot.inverse_dynamics(q, zero, qdd) - self.robot.gravity(q)
        limit = self.plan_torque_share * self.robot.tau_max
        scale = 1.0
        for h, m, lim in zip(bias.tolist(), inertial.tolist(), limit.tolist(), strict=True):
            if abs(h + m) > lim:
                room = max(lim - abs(h), 0.0)
                scale = min(scale, room / abs(m) if m else 0.0)
        return scale * qdd

    # --- the cycle -----------------------------------------------------------------------

    def _step(self, time_s, ball, q, qd):
        return super()._step(time_s, self._ball(time_s, ball), q, qd)

    def _mapping_cycle(self, time_s, ball, q, qd):
        """This cycle's reference on the plan, re-chosen and re-planned from the measured
        joints: (q_d, q̇_d, τ_d, s, time to the catch), or None where it gave up. ``s`` is
        the time past the planned catch [s] (≥ 0: caught), with the ball in the cage."""
        due = None if self.intercept is None else self.intercept[0]
        replan = time_s - self._t_plan >= self.replan_s - 1e-9
        if replan and (due is None or due - time_s >= MIN_LEAD_S or time_s > due + self.dt_s):
            # Re-chosen and re-planned, except in the plan's last moments (no intercept is
            # sooner than MIN_LEAD_S) or once it is due and the ball not in the hand.
            self._replan(time_s, ball, self._plan_start(time_s, q, qd))
        if self.candidates or (self.intercept is not None and self.intercept[0] >= time_s):
            self._t_seen_reach = time_s  # something in reach, or a plan still due
        elif self._t_seen_reach is None:
            self._t_seen_reach = time_s
        elif time_s - self._t_seen_reach > self.config.lost_ball_s:
            self._fail(q, qd, "intercept: the predicted flight no longer passes within reach")
            return None
        q_d, qd_d, qdd_d = ref = self._sample(time_s)
        self._qdd_des = qdd_d
        # The catch: the planned time has come with the ball, as seen, in the hand's cage.
        s = time_s - self.intercept[0]
        if s >= 0.0 and np.linalg.norm(ball.p - self.robot.catch_position(q)) > CAGE_M:
            s = -self.dt_s  # due, but the ball is not there: on to a new intercept
        tau_d = self.robot.inverse_dynamics(*ref)
        return q_d, qd_d, tau_d, s, self.intercept[0] - time_s


class InterceptOracle(InterceptController):
    """``intercept-oracle``: :class:`InterceptController` fed the throw's true flight
    (:meth:`observe_flight`) instead of the ball state it is given: the true state now, the
    true flight ahead (its real ball, spin, gust and deflection included). It starts when
    the cameras first have the ball, as the intercept does. An analysis controller, meant
    as the upper bound of predict-then-plan on this arm (not one on every family, measured),
    not one a robot can run."""

    def __init__(self, *args, **kwargs) -> None:
        self._truth: FlightStates | None = None
        super().__init__(*args, **kwargs)

    def observe_flight(self, flight: FlightStates) -> None:
        """The throw's true flight, sampled on a regular grid (the evaluation gives it after
        ``reset()``, :func:`catchmap.evaluation.episode.simulate`)."""
        self._truth = flight

    def reset(self) -> None:
        """Back to waiting; the last throw's true flight is forgotten."""
        super().reset()
        self._truth = None

    def _start(self, time_s, ball, q, qd) -> None:
        if self._truth is None or len(self._truth.t_s) < 2:
            self._fail(q, qd, "intercept-oracle: no true flight was given")
            return
        super()._start(time_s, ball, q, qd)

    def _ball(self, time_s: float, ball: BallState | None) -> BallState | None:
        """Once the cameras have the ball: its true state now (within the true flight's
        span; after it, the ball as given)."""
        truth = self._truth
        if ball is None or not ball.valid or truth is None or len(truth.t_s) < 2:
            return ball
        if not float(truth.t_s[0]) <= time_s <= float(truth.t_s[-1]):
            return ball
        k, truth = self._index(time_s), self._truth
        return BallState(time_s, truth.p[k], truth.v[k], truth.a[k])

    def _index(self, time_s: float) -> int:
        """The true flight's sample at ``time_s`` (the nearest)."""
        t = self._truth.t_s
        k = round((time_s - float(t[0])) / float(t[1] - t[0]))
        return min(max(k, 0), len(t) - 1)

    def _flight_ahead(self, time_s: float, ball: BallState):
        """The true flight ahead, on the prediction's grid."""
        truth, k = self._truth, self._index(time_s)
        step = max(round(PREDICT_STEP_S / float(truth.t_s[1] - truth.t_s[0])), 1)
        rows = slice(k, k + step * (self.predictor.n + 1), step)
        return truth.t_s[rows], truth.p[rows], truth.v[rows]
