"""Closed-loop simulation speed against a raw ``mj_step`` of the same scene, same run.

A closed-loop step is one 1 ms step of a throw: what the controller is given (the truth,
or stereo images, detection, triangulation and the estimator), the controller, the
measurements, the physics. The reference is ``mujoco.mj_step`` alone on the same model.
Prints the speed of each as a fraction of the reference's (higher is better).

Run: python benchmarks/bench_eval.py [--n N]
"""

import argparse
import time

import mujoco

from catchmap.ball.scenarios import generate_throws
from catchmap.evaluation.episode import build_rig, simulate


def raw_step_s(sim, throw, steps: int) -> float:
    sim.reset(throw=throw)
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(sim.model, sim.data)
    return (time.perf_counter() - start) / steps


def closed_loop_step_s(rig, throws) -> float:
    steps, start = 0, time.perf_counter()
    for throw in throws:
        trace = []
        simulate(rig, throw, trace=trace)
        steps += len(trace)
    return (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=6, help="throws per vision mode")
    args = parser.parse_args()
    throws = generate_throws(args.n, seed=0)
    for vision in ("ideal", "stereo"):
        rig = build_rig(vision=vision)
        simulate(rig, throws[0])  # warm up (compiled cycle, caches)
        loop = closed_loop_step_s(rig, throws)
        raw = raw_step_s(rig.sim, throws[0], 2000)
        print(
            f"{vision:>6}: closed-loop step {loop * 1e6:6.0f} µs, raw mj_step {raw * 1e6:4.0f} µs,"
            f" speed ratio {raw / loop:.3f}"
        )


if __name__ == "__main__":
    main()
