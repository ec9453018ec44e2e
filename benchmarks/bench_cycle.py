"""Per-cycle time of the mapping: generated C through a buffer, and the NumPy reference,
each as a ratio to one `pinocchio.rnea` call measured in the same run.

Run: python benchmarks/bench_cycle.py
"""

import time

import numpy as np
import pinocchio as pin

from catchmap.arm.robot import Robot
from catchmap.ball.flight import flight_states
from catchmap.ball.scenarios import generate_throws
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
    t_rnea = per_call(lambda: pin.rnea(robot.model, robot.data, q, v, a), 20000)
    t_fast = per_call(lambda: fast.cycle(r, rd, rdd), 20000)
    t_ref = per_call(lambda: mapping.motion(learned.alpha, r, rd, rdd, q_warm), 500)
    print(f"compiled: {fast.compiled}")
    print(f"pinocchio.rnea (reference):  {t_rnea * 1e6:8.2f} us")
    print(f"fast cycle (generated C):    {t_fast * 1e6:8.2f} us  = {t_fast / t_rnea:5.2f} x rnea")
    print(f"reference cycle (NumPy/pin): {t_ref * 1e6:8.2f} us  = {t_ref / t_rnea:5.1f} x rnea")


if __name__ == "__main__":
    main()
