"""Per-cycle time of the mapping: generated C through a buffer, and the NumPy reference,
each as a ratio to one `pinocchio.rnea` call measured in the same run; and the controller's
first cycle (the ball first seen: l_c⁻¹ without a warm start, the start correction), which
must fit in the 1 ms period.

Run: python benchmarks/bench_cycle.py
"""

import time

import numpy as np
import pinocchio as pin

from catchmap.arm.robot import Q_READY, Robot
from catchmap.ball.flight import flight_states
from catchmap.ball.scenarios import generate_throws
from catchmap.control.direct import CatchController
from catchmap.control.types import BallState, JointState
from catchmap.mapping.fast import FastMapping
from catchmap.mapping.learned import load_default_mapping
from catchmap.mapping.mapping import Mapping


def per_call(fn, n):
    best = np.inf
    for _ in range(5):  # best of five: the machine is shared and noisy
        start = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - start) / n)
    return best


def paired(reference, candidate, n: int = 5000, pairs: int = 15) -> tuple[float, float]:
    """Per-call times of ``reference`` and ``candidate`` measured back to back ``pairs``
    times: the medians, whose ratio is the median of the pairs' ratios (the machine's speed
    drifts between pairs, hardly within one)."""
    times = []
    for _ in range(pairs):
        times.append((per_call(reference, n), per_call(candidate, n)))
    ratios = [c / r for r, c in times]
    k = int(np.argsort(ratios)[len(ratios) // 2])
    return times[k]


def main() -> None:
    robot = Robot()
    learned = load_default_mapping(robot)
    mapping = Mapping(robot, learned.spec)
    states = flight_states(generate_throws(1, seed=0)[0])
    k = 150
    r, rd, rdd = states.p[k], states.v[k], states.a[k]
    first = mapping.motion(learned.alpha, r, rd, rdd)
    q_warm = first.q_c[list(mapping.spec.mapped)]
    fast = FastMapping(mapping)
    fast.start(learned.alpha, q_warm)

    q, v, a = first.q, first.qd, first.qdd
    t_rnea, t_fast = paired(
        lambda: pin.rnea(robot.model, robot.data, q, v, a), lambda: fast.cycle(r, rd, rdd)
    )
    t_ref = per_call(lambda: mapping.motion(learned.alpha, r, rd, rdd, q_warm), 500)
    print(f"compiled: {fast.compiled}")
    print(f"pinocchio.rnea (reference):  {t_rnea * 1e6:8.2f} us")
    print(
        f"fast cycle (generated C):    {t_fast * 1e6:8.2f} us  = {t_fast / t_rnea:5.2f} x rnea"
        " (median of 15 back-to-back pairs)"
    )
    print(f"reference cycle (NumPy/pin): {t_ref * 1e6:8.2f} us  = {t_ref / t_rnea:5.1f} x rnea")
    run_first = first_cycle(robot, learned, states)
    singles = []
    for _ in range(200):  # single calls: a real-time loop cares about each one
        start = time.perf_counter()
        run_first()
        singles.append(time.perf_counter() - start)
    best, median = np.min(singles), np.median(singles)
    print(
        f"first controller cycle:      {best * 1e6:8.2f} us best, {median * 1e6:.2f} us median"
        f" of 200  = {median / 1e-3:5.2f} x 1 ms"
    )


def first_cycle(robot, learned, states):
    """A call that resets the controller and runs its first cycle on the first ball state."""
    controller = CatchController(robot, learned)
    ball = BallState(states.t_s[0], states.p[0], states.v[0], states.a[0])
    joints = JointState(Q_READY.copy(), np.zeros(robot.nq))

    def run():
        controller.reset()
        controller.step(states.t_s[0], ball, joints)
        assert controller.phase == "track", controller.failure

    return run


if __name__ == "__main__":
    main()
