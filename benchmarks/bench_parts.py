"""Where a closed-loop step's time goes, by the controller's phase and the loop's part.

Runs throws as :func:`catchmap.evaluation.episode.simulate` does, timing each part of each
step (the sensor, the controller, the simulation's step, the monitor) and filing it under
the controller's phase at the step's start. Prints, per phase, its share of the steps and
each part's mean time per step as a multiple of a raw ``mj_step`` of the same scene
measured in the same run (the machine is shared: read the ratios, not the microseconds).
The timers add about a microsecond per part.

The simulation's step is its work around ``mj_step`` (the core's ``SceneStep``) and the
ball's contacts after it; ``mj_step`` is timed apart, and the simulation column is the
rest of the step.

Run: python benchmarks/bench_parts.py [--n N] [--vision ideal|stereo]
"""

import argparse
import time
import zlib
from collections import defaultdict

import mujoco
import numpy as np

from catchmap.ball.scenarios import generate_throws
from catchmap.control.types import JointState
from catchmap.evaluation.episode import build_rig
from catchmap.evaluation.monitor import Monitor

PARTS = ("sensor", "controller", "simulation", "mj_step", "monitor")  # simulation: but mj_step


def raw_step_s(sim, throw, steps: int = 1000) -> float:
    sim.reset(throw=throw)
    start = time.process_time()
    for _ in range(steps):
        mujoco.mj_step(sim.model, sim.data)
    return (time.process_time() - start) / steps


def timed_throw(rig, throw, spent, steps):
    """One throw's loop (``simulate``'s), each part's CPU time added to spent[phase][part]."""
    sim, controller, sensor = rig.sim, rig.controller, rig.sensor
    controller.reset()
    sim.reset(rig.q_start, throw)
    sensor.reset(seed=zlib.crc32(throw.name.encode()))
    monitor = Monitor(sim, rig.robot, estimate_errors=rig.vision != "ideal")
    clock, step_inner = time.process_time, mujoco.mj_step
    inner = [0.0]

    def mj_step(model, data):
        start = clock()
        step_inner(model, data)
        inner[0] += clock() - start

    mujoco.mj_step = mj_step
    try:
        watching, t_end = True, throw.t_s[-1] + 1.5
        while sim.data.time < t_end:
            phase, t = controller.phase, float(sim.data.time)
            q, qd = sim.arm_state()
            marks = [clock()]
            watching = watching and getattr(controller, "watching", True)
            ball = sensor(t) if watching else None
            marks.append(clock())
            monitor.before_step(ball)
            command = controller.step(t, ball, JointState(q, qd))
            marks.append(clock())
            inner[0] = 0.0
            sim.step(command.tau, command.q_fingers)
            marks.append(clock())
            monitor.after_step(t, command, q, qd)
            done = monitor.done(t)
            marks.append(clock())
            sensor_s, controller_s, sim_s, monitor_s = np.diff(marks)
            for part, seconds in zip(
                PARTS, (sensor_s, controller_s, sim_s - inner[0], inner[0], monitor_s), strict=True
            ):
                spent[phase][part] += seconds
            steps[phase] += 1
            if done:
                break
    finally:
        mujoco.mj_step = step_inner


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=6, help="throws")
    parser.add_argument("--vision", default="ideal", choices=("ideal", "stereo"))
    args = parser.parse_args()
    throws = generate_throws(args.n, seed=0)
    rig = build_rig(vision=args.vision)
    timed_throw(rig, throws[0], defaultdict(lambda: defaultdict(float)), defaultdict(int))
    spent, steps = defaultdict(lambda: defaultdict(float)), defaultdict(int)
    raw = []
    for throw in throws:
        raw.append(raw_step_s(rig.sim, throw))
        timed_throw(rig, throw, spent, steps)
    reference = float(np.median(raw))
    total = sum(steps.values())
    print(f"{args.vision} vision, {args.n} throws, {total} steps")
    print("each part's time per step, raw mj_step = 1")
    print(f"{'phase':>8} {'steps':>6}  " + "  ".join(f"{p:>12}" for p in PARTS))
    for phase in sorted(steps, key=lambda p: -steps[p]):
        per_step = [spent[phase][part] / steps[phase] / reference for part in PARTS]
        share = f"{100 * steps[phase] / total:5.1f}%"
        print(f"{phase:>8} {share:>6}  " + "  ".join(f"{x:12.2f}" for x in per_step))
    mean = [sum(spent[p][part] for p in steps) / total / reference for part in PARTS]
    print(f"{'all':>8} {'':>6}  " + "  ".join(f"{x:12.2f}" for x in mean))
    print(f"closed-loop step = {sum(mean):.2f} raw mj_step (its speed ratio {1 / sum(mean):.3f})")


if __name__ == "__main__":
    main()
