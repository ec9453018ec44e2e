"""Whether this arm could catch a throw at all: the catchability envelope (issue 14).

A physical bound on the throw's true flight, never the controller's outcome, in two
grades, each from the ready pose at rest in the time from when the ball is first seen:

- **catchable** (velocity-matched), where the ball crosses the catching surface: the catch
  pose within the joint limits, the matched joint speeds ``J⁻¹ v`` within ``q̇_max``, and
  that state reachable by a time-optimal trajectory (Ruckig) by the crossing;
- where that is not open, **by impact**: anywhere on the ball's path, the hand's catch
  point at the ball (inverse kinematics, J3 at 0) in a pose within the limits, reached, at
  any speed, before the ball gets there (a catch then needs the hand to absorb the
  impact).

Both reaches use the speed limits and, per joint, the largest acceleration it has anywhere
alone (``τ_max / min_q M_ii(q)``, gravity and coupling ignored), jerk practically
unlimited: optimistic, so a throw called not catchable is not catchable by any controller,
while one called catchable may still be beyond a real one.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np

from catchmap.ball.flight import flight_states
from catchmap.errors import MappingError, UnreachableThrow

REACH_JERK = 1e6  # [rad/s³]: jerk practically unlimited


@dataclass(frozen=True)
class Catchability:
    """A throw's verdict.

    Attributes:
        catchable: the velocity-matched catch is within the limits and reachable in the
            time left (the issue's "feasible").
        why: what rules it out ("" when catchable).
        time_left_s: from the first sight of the ball to its crossing of the catching
            surface [s] (NaN: it never crosses).
        reach_s: the time-optimal reach of the catch state from the ready pose [s] (NaN:
            no catch state within the limits).
        by_impact: where the matched catch is not open, whether a catch by impact is
            (None: not asked, the matched one is).
    """

    catchable: bool
    why: str
    time_left_s: float
    reach_s: float
    by_impact: bool | None = None


@functools.lru_cache(maxsize=4)
def best_accelerations(robot) -> tuple[float, ...]:
    """Per joint, the largest acceleration it has alone anywhere: τ_max / min M_ii over a
    grid of poses within the limits (5 per joint) [rad/s²]."""
    grids = [np.linspace(lo, hi, 5) for lo, hi in zip(robot.q_min, robot.q_max, strict=True)]
    least = np.full(robot.nq, np.inf)
    for q in itertools.product(*grids):
        least = np.minimum(least, np.diag(robot.mass_matrix(np.array(q))))
    return tuple(float(x) for x in robot.tau_max / least)


_COMPUTE = object()


def catchability(mapping, throw, q_ready: np.ndarray, feasibility=_COMPUTE) -> Catchability:
    """The envelope's verdict on ``throw`` (its true flight) for ``mapping``'s arm and
    catching surface, from the ready pose ``q_ready``. ``feasibility``: the throw's
    :func:`catchmap.mapping.trace.catch_feasibility` where already computed (None: it
    never reaches the catching surface, or l_c⁻¹ fails on it); by default computed here."""
    matched = _matched(mapping, throw, q_ready, feasibility)
    if matched.catchable:
        return matched
    impact = _impact_reachable(mapping, throw, q_ready)
    return Catchability(False, matched.why, matched.time_left_s, matched.reach_s, impact)


def _matched(mapping, throw, q_ready: np.ndarray, feasibility) -> Catchability:
    """The velocity-matched catch at the catching surface."""
    from catchmap.mapping.trace import catch_feasibility

    robot = mapping.robot
    if feasibility is _COMPUTE:
        try:
            feasibility = catch_feasibility(mapping, flight_states(throw), throw.name)
        except (UnreachableThrow, MappingError):
            feasibility = None
    if feasibility is None:
        return Catchability(False, "never crosses the catching surface", math.nan, math.nan)
    time_left = float(feasibility.t_catch_s - throw.t_s[0])
    try:
        q_map, _ = mapping.solve(feasibility.r_catch)
    except MappingError:
        return Catchability(False, "no catch pose on the catching surface", time_left, math.nan)
    q_star, qd_star = mapping.full(q_map), np.asarray(feasibility.qd_catch, dtype=float)
    outside = [j for j in range(robot.nq) if not robot.q_min[j] <= q_star[j] <= robot.q_max[j]]
    if outside:
        return Catchability(
            False, f"catch pose beyond J{outside[0] + 1}'s limit", time_left, math.nan
        )
    if not feasibility.feasible:
        j = int(np.argmax(feasibility.ratio))
        why = f"catch needs J{j + 1} at {feasibility.ratio[j]:.2f} of its speed limit"
        return Catchability(False, why, time_left, math.nan)
    reach = reach_time(robot, q_ready, q_star, qd_star)
    if not reach <= time_left:
        return Catchability(
            False, f"reach takes {reach:.3f} s, {time_left:.3f} s left", time_left, reach
        )
    return Catchability(True, "", time_left, reach)


IMPACT_STEP_S = 0.005  # the ball's path is tried every 5 ms


def _impact_reachable(mapping, throw, q_ready: np.ndarray) -> bool:
    """Whether the hand's catch point can be at the ball somewhere on its path before the
    ball is: per joint, the time-optimal move at any final speed (accelerate at the best
    acceleration, cruise at the speed limit), the slowest joint's time."""
    robot = mapping.robot
    t, p = np.asarray(throw.t_s), np.asarray(throw.p_world)
    stride = max(1, round(IMPACT_STEP_S / max(float(np.median(np.diff(t))), 1e-6)))
    a, v = np.array(best_accelerations(robot)), robot.qd_max
    joints = [int(j) for j in mapping.spec.mapped]
    for k in range(stride, len(t), stride):
        try:
            q_warm = mapping.full(mapping.solve(p[k])[0])
        except MappingError:
            continue
        q = robot.solve_catch_point(p[k], q_warm, joints, 8)
        miss = np.linalg.norm(robot.catch_position(q) - p[k])
        if not (miss < 0.01 and robot.within_joint_limits(q)):
            continue
        d = np.abs(q - q_ready)
        free = np.where(d <= v**2 / (2 * a), np.sqrt(2 * d / a), d / v + v / (2 * a))
        if float(np.max(free)) <= t[k] - t[0]:
            return True
    return False


def reach_time(robot, q_from: np.ndarray, q_to: np.ndarray, qd_to: np.ndarray) -> float:
    """The time-optimal duration from ``q_from`` at rest to (``q_to``, ``qd_to``) under the
    speed limits and :func:`best_accelerations` (Ruckig) [s]; inf where it has none."""
    import ruckig

    n = robot.nq
    otg, inp, trajectory = ruckig.Ruckig(n), ruckig.InputParameter(n), ruckig.Trajectory(n)
    inp.current_position = [float(x) for x in q_from]
    inp.current_velocity = inp.current_acceleration = [0.0] * n
    inp.target_position = [float(x) for x in q_to]
    inp.target_velocity = [float(x) for x in qd_to]
    inp.target_acceleration = [0.0] * n
    inp.max_velocity = [float(x) for x in robot.qd_max]
    inp.max_acceleration = list(best_accelerations(robot))
    inp.max_jerk = [REACH_JERK] * n
    try:
        status = otg.calculate(inp, trajectory)
    except ruckig.RuckigError:
        return math.inf
    if status not in (ruckig.Result.Working, ruckig.Result.Finished):
        return math.inf
    return float(trajectory.duration)
