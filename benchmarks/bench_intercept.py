"""Per-cycle time of the ``intercept`` controller's ``step`` over whole simulated throws
(paper throws, ideal vision), each call timed in the closed loop: the median and p99 of
the tracking cycles and of all cycles, as ratios to the direct controller's step on the
same throws and to one ``pinocchio.rnea`` call, all measured in the same run; and whether
they fit in the 1 ms period.

Run: python benchmarks/bench_intercept.py
"""

import time

import numpy as np
import pinocchio as pin

from catchmap.ball.scenarios import generate_throws
from catchmap.evaluation.episode import build_rig, simulate

THROWS = 5
PERIOD_NS = 1_000_000


def cycle_times(name: str, throws) -> tuple[np.ndarray, np.ndarray]:
    """Every ``step`` of controller ``name`` over ``throws``, simulated: its time [ns] and
    whether the command it gave was a tracking one."""
    rig = build_rig(controller_name=name)
    controller, step = rig.controller, rig.controller.step
    times, tracking = [], []

    def timed(time_s, ball, joints):
        start = time.perf_counter_ns()
        command = step(time_s, ball, joints)
        times.append(time.perf_counter_ns() - start)
        tracking.append(command.phase == "track")
        return command

    controller.step = timed  # what simulate() calls, on this instance only
    for throw in throws:
        simulate(rig, throw)
    return np.array(times), np.array(tracking)


def rnea_ns(n: int = 20000) -> float:
    """One ``pinocchio.rnea`` call on the arm [ns], best of five runs of ``n``."""
    rig = build_rig()
    model, data = rig.robot.model, rig.robot.data
    rng = np.random.default_rng(0)
    q, v, a = (rng.uniform(-1.0, 1.0, model.nq) for _ in range(3))
    best = np.inf
    for _ in range(5):  # best of five: the machine is shared and noisy
        start = time.perf_counter_ns()
        for _ in range(n):
            pin.rnea(model, data, q, v, a)
        best = min(best, (time.perf_counter_ns() - start) / n)
    return best


def stats(times: np.ndarray) -> tuple[float, float]:
    """(median, p99) [ns]."""
    return float(np.median(times)), float(np.percentile(times, 99))


def main() -> None:
    throws = generate_throws(THROWS, seed=0, scenario="paper")
    rnea = rnea_ns()
    measured = {name: cycle_times(name, throws) for name in ("direct", "intercept")}
    print(f"{THROWS} paper throws, ideal vision; pinocchio.rnea (reference): {rnea:.0f} ns")
    print(
        f"{'':32s}{'cycles':>8s}{'median us':>11s}{'p99 us':>10s}{'x direct':>16s}{'x rnea':>14s}"
    )
    ref = {}
    for part in ("tracking", "all"):
        for name in ("direct", "intercept"):
            times, tracking = measured[name]
            chosen = times[tracking] if part == "tracking" else times
            median, p99 = stats(chosen)
            ref.setdefault(part, (median, p99))
            d_med, d_p99 = ref[part]
            print(
                f"{name + ' step, ' + part + ' cycles':32s}{len(chosen):8d}"
                f"{median / 1e3:11.1f}{p99 / 1e3:10.1f}"
                f"{median / d_med:8.1f}{p99 / d_p99:8.1f}"
                f"{median / rnea:7.0f}{p99 / rnea:7.0f}"
            )
    for part in ("tracking", "all"):
        times, tracking = measured["intercept"]
        median, p99 = stats(times[tracking] if part == "tracking" else times)
        print(
            f"intercept, {part} cycles, within 1 ms: median {median <= PERIOD_NS} "
            f"({median / PERIOD_NS:.2f} x 1 ms), "
            f"p99 {p99 <= PERIOD_NS} ({p99 / PERIOD_NS:.2f} x 1 ms)"
        )
    print("(ratio columns: median, p99)")


if __name__ == "__main__":
    main()
