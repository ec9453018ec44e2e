"""Closed-loop simulation speed against a raw ``mj_step`` of the same scene, same run.

A closed-loop step is one 1 ms step of a throw: what the controller is given (the truth,
or stereo images, detection, triangulation and the estimator), the controller, the
measurements, the physics. The reference is ``mujoco.mj_step`` alone on the same model.
Prints the speed of each as a fraction of the reference's (higher is better), and the same
for a whole throw as a campaign runs it (``run_throw``: the feasibility analysis and the
verdict too).

Times are this process's CPU time (``time.process_time``), so that other work on a shared
machine counts less; each throw is paired with a run of the reference just before it, and
the ratio printed is the median over the pairs (the machine's speed drifts between pairs,
hardly within one).

Run: python benchmarks/bench_eval.py [--n N]
"""

import argparse
import time

import mujoco
import numpy as np

from catchmap.ball.scenarios import generate_throws
from catchmap.evaluation.episode import build_rig, run_throw, simulate


def raw_step_s(sim, throw, steps: int) -> float:
    sim.reset(throw=throw)
    start = time.process_time()
    for _ in range(steps):
        mujoco.mj_step(sim.model, sim.data)
    return (time.process_time() - start) / steps


def timed_steps(run) -> tuple[float, int]:
    """(CPU seconds, simulated steps) of one throw run by ``run``."""
    start = time.process_time()
    steps = run()
    return time.process_time() - start, steps


def ratios(rig, throws, run) -> tuple[float, float, float]:
    """Median (raw step [s], closed-loop step [s], raw / closed-loop) over the throws."""
    pairs = []
    for throw in throws:
        raw = raw_step_s(rig.sim, throw, 1000)
        seconds, steps = timed_steps(lambda throw=throw: run(rig, throw))
        pairs.append((raw, seconds / steps, raw * steps / seconds))
    return tuple(float(np.median(column)) for column in zip(*pairs, strict=True))


def stepped(rig, throw, _ran=None) -> int:
    """How many steps the simulation took on ``throw`` (just run: ``_ran`` is what the run
    returned): every one, the judge's shake included (it runs the controller and the
    physics as the throw does)."""
    return round((float(rig.sim.data.time) - float(throw.t_s[0])) / rig.sim.dt_s)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=6, help="throws per vision mode")
    args = parser.parse_args()
    throws = generate_throws(args.n, seed=0)
    for vision in ("ideal", "stereo"):
        rig = build_rig(vision=vision)
        run_throw(throws[0], rig)  # warm up (compiled cycle, caches)
        # Every simulated step counts, the shake's too: until 2026-12-24 the shake's steps
        # (1,200 a held ball) were timed but not counted, and the ratio read half or less.
        raw, loop, ratio = ratios(rig, throws, lambda r, t: stepped(r, t, simulate(r, t)))
        _, whole, whole_ratio = ratios(rig, throws, lambda r, t: stepped(r, t, run_throw(t, r)))
        print(
            f"{vision:>6}: closed-loop step {loop * 1e6:6.0f} µs, raw mj_step {raw * 1e6:4.0f} µs,"
            f" speed ratio {ratio:.3f}; with the throw's analysis {whole * 1e6:6.0f} µs,"
            f" ratio {whole_ratio:.3f}"
        )


if __name__ == "__main__":
    main()
