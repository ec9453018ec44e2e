"""How throws run under a learned mapping: peaks against the limits, margins, the cost E."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from catchmap.arm.robot import Robot
from catchmap.learning.problem import ThrowData


@dataclass(frozen=True)
class ThrowReport:
    """How one throw runs under a mapping.

    Attributes:
        name: the throw. within_limits: every limit held from start to catch.
        peak_tau, peak_qd: peak |τ|/τ_max and |q̇|/ω_max per joint, shape (m,).
        q_margin: smallest distance to a joint limit over the motion [rad] (< 0: crossed).
        cost: E of eq. 11, mean over samples of Σ_j (τ_j/τ_max,j)² + (q̇_j/ω_max,j)².
        catch_speed_ratio: peak of |J^-1 ṙ_o|/ω_max at the catch (> 1: infeasible for
            any α).
    """

    name: str
    within_limits: bool
    peak_tau: np.ndarray
    peak_qd: np.ndarray
    q_margin: float
    cost: float
    catch_speed_ratio: float


def report_throw(robot: Robot, data: ThrowData, alpha_star: np.ndarray) -> ThrowReport:
    """Run the mapping along a throw (reference dynamics) and check it against the limits."""
    q, qd, qdd = data.desired(alpha_star)
    tau = np.array([robot.inverse_dynamics(*row) for row in zip(q, qd, qdd, strict=True)])
    peak_tau = np.max(np.abs(tau), axis=0) / robot.tau_max
    peak_qd = np.max(np.abs(qd), axis=0) / robot.qd_max
    margin = float(min(np.min(q - robot.q_min), np.min(robot.q_max - q)))
    cost = float(np.mean(np.sum((tau / robot.tau_max) ** 2 + (qd / robot.qd_max) ** 2, axis=1)))
    within = bool(np.all(peak_tau <= 1.0) and np.all(peak_qd <= 1.0) and margin >= 0.0)
    catch_ratio = float(np.max(np.abs(data.trace.qd_catch) / robot.qd_max))
    return ThrowReport(data.trace.name, within, peak_tau, peak_qd, margin, cost, catch_ratio)


def summarize_reports(robot, datas: list[ThrowData], alpha: np.ndarray) -> dict:
    """Figures of a set of throws under α* and under α* = 0 (JSON-ready)."""
    zero = np.zeros_like(alpha)
    reps = [report_throw(robot, d, alpha) for d in datas]
    reps0 = [report_throw(robot, d, zero) for d in datas]
    return {
        "n": len(reps),
        "within_limits_fraction": float(np.mean([r.within_limits for r in reps])),
        "within_limits_fraction_unoptimized": float(np.mean([r.within_limits for r in reps0])),
        "cost_ratio": float(sum(r.cost for r in reps) / sum(r.cost for r in reps0)),
        "catch_feasible_fraction": float(np.mean([r.catch_speed_ratio <= 1.0 for r in reps])),
        "peak_tau_ratio": np.max([r.peak_tau for r in reps], axis=0).round(4).tolist(),
        "peak_qd_ratio": np.max([r.peak_qd for r in reps], axis=0).round(4).tolist(),
        "peak_tau_ratio_unoptimized": np.max([r.peak_tau for r in reps0], axis=0).round(4).tolist(),
        "min_joint_margin_rad": float(min(r.q_margin for r in reps)),
        "catch_speed_ratio_max": float(max(r.catch_speed_ratio for r in reps)),
    }
