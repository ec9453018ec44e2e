"""Worst-case controller cycle: every ``step`` of a campaign timed in the closed loop (as
``eval --json`` records them in ``controller_cycle_us``): its median, p99, p99.9 and max,
and the throws' first cycles given the ball (the cold start), per controller, each also as
a ratio to one ``pinocchio.rnea`` call measured in the same run, and against the figures
issue 30 asks of the real-time core (p99 <= 50 us, max <= 200 us, first cycle included).
Quantiles are bin edges, at most 4% above the true ones (catchmap.evaluation.timing); the
max is exact.

Run: python benchmarks/bench_worst_cycle.py [--n 20] [--controllers direct,intercept]
     [--vision ideal] [--scenario paper]
"""

import argparse
import time

import numpy as np
import pinocchio as pin

from catchmap.arm.robot import Robot
from catchmap.ball.scenarios import generate_throws
from catchmap.evaluation.campaign import evaluate_many

P99_US, MAX_US = 50.0, 200.0  # issue 30's figures


def rnea_us(n: int = 20000) -> float:
    """One ``pinocchio.rnea`` call on the arm [us], best of five runs of ``n``."""
    robot = Robot()
    rng = np.random.default_rng(0)
    q, v, a = (rng.uniform(-1.0, 1.0, robot.model.nq) for _ in range(3))
    best = np.inf
    for _ in range(5):  # best of five: the machine is shared and noisy
        start = time.perf_counter_ns()
        for _ in range(n):
            pin.rnea(robot.model, robot.data, q, v, a)
        best = min(best, (time.perf_counter_ns() - start) / n)
    return best / 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--controllers", default="direct,intercept")
    parser.add_argument("--vision", default="ideal")
    parser.add_argument("--scenario", default="paper")
    args = parser.parse_args()
    throws = generate_throws(args.n, seed=args.seed, scenario=args.scenario)
    reference = rnea_us()
    print(f"{args.n} {args.scenario} throws (seed {args.seed}), vision {args.vision}, 1 process")
    print(f"reference: one pinocchio.rnea call {reference:.2f} us (best of five)")
    head = f"{'':<12}{'cycles':>8}" + "".join(
        f"{k:>13}" for k in ("median", "p99", "p99.9", "max", "first seen")
    )
    print(head + "   [us; x rnea below]")
    for name in args.controllers.split(","):
        _, summary = evaluate_many(throws, workers=1, vision=args.vision, controller=name)
        c = summary.controller_cycle_us
        values = [c["median"], c["p99"], c["p999"], c["max"], c["first_seen_max"]]
        print(f"{name:<12}{c['cycles']:>8}" + "".join(f"{v:>13.1f}" for v in values))
        print(f"{'':<20}" + "".join(f"{v / reference:>13.1f}" for v in values))
        print(
            f"{'':<20}p99 <= {P99_US:g} us: {c['p99'] <= P99_US}; "
            f"max <= {MAX_US:g} us: {c['max'] <= MAX_US}"
        )


if __name__ == "__main__":
    main()
