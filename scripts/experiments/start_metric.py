"""Experiment (issue 14): the start correction closest to α* in E's metric instead of the
Euclidean one, on the same throws.

The metric is the Gauss-Newton Hessian H of the learning cost E (eq. 11, torque and speed
terms) at the shipped α*, over the mapping's own training throws (100, seed 1), in the
coefficients α themselves (no start correction). The correction is then
``α = α* + H⁻¹Cᵀ(C H⁻¹ Cᵀ)⁻¹(d − Cα*)`` over all joints at once (C: start continuity).
Each family's throws run with the Euclidean correction and with this one.

    python scripts/experiments/start_metric.py --families late,mocap --n 50 --vision ideal

Measured (2026-12-14, ideal vision, seed 21, on-palm rule not yet in): `late` 31 of 50
caught with the Euclidean correction, 16 with the metric one (declines 18 -> 31); the real
flights 3 -> 4 of 12. It is not used: the Euclidean correction stays.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses

import numpy as np

import catchmap.control.direct as direct
from catchmap.arm.robot import Robot
from catchmap.ball.scenarios import generate_throws
from catchmap.ball.throw_file import read_throws
from catchmap.evaluation.episode import build_rig, run_throw
from catchmap.learning.learn import _trace_all
from catchmap.learning.problem import build_problem, prepare
from catchmap.mapping.fast import FastTrace
from catchmap.mapping.learned import load_default_mapping
from catchmap.mapping.mapping import Mapping


def cost_metric(robot, learned, n=100, seed=1, stride=4) -> np.ndarray:
    """E's Gauss-Newton Hessian at α* over the training throws, in vec(α) (column-major)."""
    mapping = Mapping(robot, learned.spec)
    traces, _, _ = _trace_all(
        mapping, generate_throws(n, seed=seed, robot=robot), FastTrace(mapping), "", False
    )
    K, m = learned.alpha.shape
    identity = {"correction_P": np.eye(K), "correction_R": np.zeros((K, m))}
    datas = [dataclasses.replace(prepare(mapping, t), **identity) for t in traces]
    return (
        build_problem(mapping, datas, stride=stride).evaluate(learned.alpha.T.ravel()).gauss_newton
    )


def metric_correction(H: np.ndarray):
    """A drop-in for :func:`catchmap.mapping.start.start_correction` in the metric H."""
    G = np.linalg.inv(H + 1e-9 * np.trace(H) / len(H) * np.eye(len(H)))

    def correct(alpha_star, phi0, phi_d0, q_err0, qd_err0, weights=None):
        K, m = alpha_star.shape
        C = np.kron(np.eye(m), np.vstack([phi0, phi_d0]))
        a, d = alpha_star.T.ravel(), np.vstack([q_err0, qd_err0]).T.ravel()
        GC = G @ C.T
        return (a + GC @ np.linalg.solve(C @ GC, d - C @ a)).reshape(m, K).T

    return correct


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--families", default="late,lob,paper")
    parser.add_argument("--throws", help="a folder of throw files, run as family 'files'")
    parser.add_argument("--n", type=int, default=50)
    parser.add_argument("--seed", type=int, default=21)
    parser.add_argument("--vision", default="ideal")
    args = parser.parse_args()
    robot = Robot()
    metric = metric_correction(cost_metric(robot, load_default_mapping(robot)))
    euclidean = direct.start_correction
    families = args.families.split(",") + (["files"] if args.throws else [])
    for family in families:
        if family == "files":
            throws = read_throws(args.throws)
        else:
            throws = generate_throws(args.n, seed=args.seed, scenario=family)
        for name, correction in (("euclidean", euclidean), ("metric", metric)):
            direct.start_correction = correction
            rig = build_rig(vision=args.vision)
            records = [run_throw(t, rig) for t in throws]
            misses = collections.Counter(r.reason for r in records if not r.success)
            caught = sum(r.success for r in records)
            print(
                f"{family:8s} {name:9s} {caught}/{len(records)}; misses {dict(misses)}", flush=True
            )
        direct.start_correction = euclidean


if __name__ == "__main__":
    main()
