"""Solving the learning problem with SLSQP; a result that says whether it converged."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from catchmap.learning.problem import LearnProblem


@dataclass(frozen=True)
class LearnResult:
    """The learned α* and how the solver got there.

    Attributes:
        alpha: α*, shape (K, m). status: the solver's message. success: whether it
        converged. iterations: solver iterations. seconds: solve time [s].
        slack: the remaining soft-constraint violation, as a fraction of the limits (0 when
        every training sample is within ``margin`` of every limit).
    """

    alpha: np.ndarray
    status: str
    success: bool
    iterations: int
    seconds: float
    slack: float

    def is_optimal(self) -> bool:
        """Whether the solver stopped on its own optimality criterion (not a cap or failure)."""
        return self.success


def solve(problem: LearnProblem, max_iter: int = 300, progress: bool = False) -> LearnResult:
    """α* of a built problem, by SLSQP on the exact gradients.

    Args:
        max_iter: SLSQP's iteration cap (reaching it is reported, not hidden).
        progress: show a progress bar of the iterations.
    """
    from scipy.optimize import minimize

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=max_iter, desc="learning α*", unit="it", leave=False)
    start = time.perf_counter()
    result = minimize(
        problem.objective,
        problem.x0,
        jac=True,
        method="SLSQP",
        bounds=problem.bounds,
        constraints=[
            {
                "type": "ineq",
                "fun": lambda x: problem.constraints(x)[0],
                "jac": lambda x: problem.constraints(x, want_jac=True)[1],
            }
        ],
        options={"maxiter": max_iter, "ftol": 1e-7},
        callback=(lambda _: bar.update(1)) if bar is not None else None,
    )
    seconds = time.perf_counter() - start
    if bar is not None:
        bar.close()
    return LearnResult(
        alpha=problem.alpha(result.x),
        status=str(result.message),
        success=bool(result.success),
        iterations=int(result.nit),
        seconds=seconds,
        slack=max(float(result.x[problem.n_alpha]), 0.0),
    )
