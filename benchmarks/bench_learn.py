"""Learning time of the default training set (`catchmap learn` without held-out throws),
as seconds and as a ratio to a fixed reference workload timed in the same run.

Run: python benchmarks/bench_learn.py
"""

import time

import numpy as np
import pinocchio as pin

from catchmap.arm.robot import Robot
from catchmap.learning.learn import LearnConfig, learn_mapping


def reference_seconds() -> float:
    """10,000 analytical RNEA derivative calls: the learning's inner operation."""
    robot = Robot()
    rng = np.random.default_rng(0)
    states = rng.uniform(-1.0, 1.0, (10_000, 3, 4))
    start = time.perf_counter()
    for q, v, a in states:
        pin.computeRNEADerivatives(robot.model, robot.data, q, v, a)
    return time.perf_counter() - start


def main() -> None:
    ref_before = reference_seconds()
    start = time.perf_counter()
    _, summary = learn_mapping(LearnConfig(n_heldout=0))
    seconds = time.perf_counter() - start
    ref = min(ref_before, reference_seconds())
    solver = summary["solver"]
    print(
        f"default training set: {summary['train']['n']} throws, "
        f"within limits {summary['train']['within_limits_fraction']:.0%}"
    )
    verdict = "converged" if solver["converged"] else "NOT converged"
    print(
        f"learning: {seconds:.1f} s in all (goal <= 30 s on 2 cores), of which the solver "
        f"{solver['seconds']:.1f} s: {verdict} in {solver['iterations']} iterations "
        f"({solver['status']}; objective {solver['objective']:.6f})"
    )
    print(f"reference (10k RNEA derivatives): {ref:.3f} s; learning = {seconds / ref:.0f} x ref")


if __name__ == "__main__":
    main()
