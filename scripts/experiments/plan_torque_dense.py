"""How far above its torque share an ``intercept`` plan goes between the instants the
controller checks: every plan of 12 throws (paper, late and deflect, 4 each, development
seed 3001, ideal ball states, the arm exactly on its reference) sampled densely, its
inverse dynamics against the limits. The comment on ``PLAN_TORQUE_SHARE`` quotes it.

    python scripts/experiments/plan_torque_dense.py [--samples 400]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from catchmap.arm.robot import Q_READY, Robot
from catchmap.ball.flight import flight_states
from catchmap.ball.scenarios import generate_throws
from catchmap.control.intercept import PLAN_TORQUE_SHARE, InterceptController
from catchmap.control.types import BallState, JointState
from catchmap.mapping.learned import load_default_mapping


def plan_shares(controller, robot, throw, samples: int) -> list[float]:
    """Each plan's largest torque share at ``samples`` instants along it, over one throw."""
    states = flight_states(throw)
    controller.reset()
    q, qd = Q_READY.copy(), np.zeros(robot.nq)
    plans, shares = [], []  # the plans held, so that no two share an id
    for k in range(min(300, len(states.t_s))):
        ball = BallState(states.t_s[k], states.p[k], states.v[k], states.a[k])
        command = controller.step(states.t_s[k], ball, JointState(q, qd))
        q, qd = command.q_des, command.qd_des
        plan = controller._trajectory
        if plan is None or any(plan is p for p in plans):
            continue
        plans.append(plan)
        for t in np.linspace(0.0, plan.duration, samples):
            q_t, qd_t, qdd_t = (np.array(x) for x in plan.at_time(t)[:3])
            tau = robot.inverse_dynamics(q_t, qd_t, qdd_t)
            shares.append(float(np.max(np.abs(tau) / robot.tau_max)))
    return shares


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=400, help="instants along each plan")
    args = parser.parse_args(argv)
    robot = Robot()
    controller = InterceptController(robot, load_default_mapping(robot))
    shares = []
    for family in ("paper", "late", "deflect"):
        for throw in generate_throws(4, 3001, family):
            shares += plan_shares(controller, robot, throw, args.samples)
    plans = len(shares) // args.samples
    top = max(shares)
    print(f"{plans} plans, {args.samples} instants each: largest torque share {top:.4f}")
    print(f"the plans' share {PLAN_TORQUE_SHARE}: {top - PLAN_TORQUE_SHARE:+.4f} over it")
    return 0


if __name__ == "__main__":
    sys.exit(main())
