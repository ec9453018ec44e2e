"""Solving the learning problem by SQP on the exact gradients; a result that says whether
it converged.

The problem (:class:`catchmap.learning.problem.LearnProblem`) has few unknowns (K·m
coefficients and 3m slacks) and very many samplewise constraints, of which only those near
a limit matter. Each iteration solves the quadratic program of the step: the cost's
Gauss-Newton model (the cost is a weighted sum of squares), the constraints linearized
with their exact Jacobians. Only the constraints near their bound enter the QP; the step
is then checked against the linearization of every sample and the QP solved again with
any it breaks, so the step is that of the QP over all samples. A backtracking line search
on the objective itself (the slack is the exact ℓ1 penalty) makes every step a descent.
The stopping test is the first-order (KKT) one: at the QP's solution its multipliers make
the Lagrangian's gradient (H + μI) d, so a step that vanishes is a KKT point of eq. 11
whatever the Hessian model.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from catchmap.learning.problem import LearnProblem


@dataclass(frozen=True)
class LearnResult:
    """The learned α* and how the solver got there.

    Attributes:
        alpha: α*, shape (K, m). status: the solver's message. success: whether it
        stopped on its optimality test. iterations: SQP iterations. seconds: solve time [s].
        slack: the remaining violation of the limits on the training samples, as a
        fraction of a limit beyond ``margin`` (0 when every limit is met), the largest over
        limits and joints. kkt_residual: the largest entry of the Lagrangian's gradient at
        the last iterate, with the last QP's multipliers [scaled cost per unit of x].
        objective: the scaled cost plus the slack penalty at α* (1 at α* = 0 when α* = 0
        meets every limit).
    """

    alpha: np.ndarray
    status: str
    success: bool
    iterations: int
    seconds: float
    slack: float
    kkt_residual: float
    objective: float

    def is_optimal(self) -> bool:
        """Whether the solver stopped on its own optimality criterion (not a cap or failure)."""
        return self.success


@dataclass(frozen=True)
class _Step:
    d: np.ndarray  # step in a, shape (n_alpha,)
    decrease: float  # decrease of the objective's model (linear constraints) [scaled cost]
    kkt: float  # largest entry of the Lagrangian's gradient (the KKT residual)
    rows: int  # constraints the QP held


def _qp(problem: LearnProblem, ev, rows, prox: float):
    """The step's QP over the given rows (s, kind, joint, sign) in z = (d, σ_new):
    min ½ dᵀ(H + μI)d + ∇Eᵀd + ρ Σ σ_new + ½ μ_σ |σ_new − σ|²  s.t. sign·(v + ∂v d) ≤
    margin + σ_new, σ_new ≥ 0. The proximal terms keep the QP strictly convex (DAQP needs
    it) and vanish at a fixed point; μ_σ is small against ρ."""
    n, G = problem.n_alpha, 3 * problem.m
    s, k, j, sign = rows
    A = np.zeros((len(s), n + G))
    A[:, :n] = sign[:, None] * problem.jacobian_rows(ev, s, k, j)
    A[np.arange(len(s)), n + k * problem.m + j] = -1.0
    upper = problem.margin - sign * ev.values[s, k, j]
    hess = np.zeros((n + G, n + G))
    mu, mu_sigma = prox * float(np.trace(ev.gauss_newton)) / n, 1e-4 * problem.slack_penalty
    hess[:n, :n] = ev.gauss_newton + mu * np.eye(n)
    hess[n:, n:] = mu_sigma * np.eye(G)
    sigma = ev.slack.ravel()
    grad = np.r_[ev.grad, problem.slack_penalty - mu_sigma * sigma]
    solver = ca.conic(
        "learn_step",
        "daqp",
        {"h": ca.Sparsity.dense(n + G, n + G), "a": ca.Sparsity.dense(len(s), n + G)},
        # DAQP's default primal tolerance (1e-6) leaves the step visibly outside its rows.
        {"error_on_fail": False, "daqp": {"primal_tol": 1e-10}},
    )
    lower = np.r_[np.full(n, -np.inf), np.zeros(G)]
    sol = solver(h=hess, g=grad, a=A, lba=-np.inf, uba=upper, lbx=lower, ubx=np.inf)
    z = np.asarray(sol["x"]).ravel()
    if not solver.stats()["success"] or np.max(A @ z - upper, initial=0.0) > 1e-7:
        return None
    # The QP's stationarity, H z + g + Aᵀλ = 0, makes the gradient of eq. 11's Lagrangian
    # at the current point (with the QP's multipliers) −(H z + g − ∇f): its largest entry is
    # the KKT residual.
    kkt = float(np.max(np.abs(hess @ (z - np.r_[np.zeros(n), sigma]))))
    return z[:n], z[n:].reshape(3, problem.m), kkt


def _rows(mask: np.ndarray):
    s, k, j, side = np.nonzero(mask)
    return s, k, j, np.where(side == 0, 1.0, -1.0)


def _step(problem: LearnProblem, ev, band: float, prox: float) -> _Step | None:
    """The SQP step at ev: the QP over the constraints within ``band`` of their bound, and
    again with any constraint its linearization breaks, until none is broken (then it is
    the step of the QP over every sample); None if a QP fails or that does not settle."""
    bound = problem.margin + ev.slack[None]
    signed = np.stack([ev.values, -ev.values], axis=-1)  # (N, 3, m, 2)
    mask = signed >= (bound - band)[..., None]
    for _ in range(20):
        out = _qp(problem, ev, _rows(mask), prox)
        if out is None:
            return None
        d, sigma, kkt = out
        linear = problem.linearize(ev, d)
        broken = np.stack([linear, -linear], axis=-1) > (problem.margin + sigma + 1e-9)[..., None]
        if not np.any(broken & ~mask):
            break
        mask |= broken
    else:
        return None
    slack_lin = np.maximum(np.max(np.abs(linear), axis=0) - problem.margin, 0.0)
    model = ev.cost + ev.grad @ d + problem.slack_penalty * float(np.sum(slack_lin))
    return _Step(d, ev.merit - model, kkt, int(np.count_nonzero(mask)))


def _line_search(problem: LearnProblem, a, ev, step: _Step):
    """Backtracking (Armijo) on the objective along the step: the new point and its
    evaluation, or None when no step length descends."""
    t = 1.0
    while t > 1e-10:
        trial = problem.evaluate(a + t * step.d)
        if trial.merit <= ev.merit - 1e-4 * t * step.decrease:
            return a + t * step.d, trial
        t *= 0.5
    return None


def solve(
    problem: LearnProblem,
    max_iter: int = 100,
    tol: float = 1e-9,
    progress: bool = False,
) -> LearnResult:
    """α* of a built problem, by SQP on the exact gradients (see the module's notes).

    Args:
        max_iter: the iteration cap (reaching it is reported, not hidden).
        tol: converged when the step's predicted decrease of the objective is below
            ``tol`` times max(1, objective) (the objective is 1 at α* = 0 on an arm that
            meets its limits): the step and the KKT residual vanish with it.
        progress: show a progress bar of the iterations.
    """
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=max_iter, desc="learning α*", unit="it", leave=False)
    start = time.perf_counter()
    a = problem.x0.copy()
    ev = problem.evaluate(a)
    status, success, kkt, iterations = "iteration limit reached", False, np.inf, 0
    while iterations < max_iter:
        iterations += 1
        step = _step(problem, ev, band=0.3, prox=1e-8)
        if step is None:
            status = "the step's QP failed"
            break
        kkt = step.kkt
        if step.decrease < -tol * max(1.0, ev.merit):
            status = "the step's QP is inconsistent (its model rises)"
            break
        if step.decrease <= tol * max(1.0, ev.merit):
            status = f"KKT point: the step's predicted decrease is {step.decrease:.1e}"
            success = True
            break
        searched = _line_search(problem, a, ev, step)
        if searched is None:
            status = "line search failed: no descent along the step"
            break
        a, ev = searched
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return LearnResult(
        alpha=problem.alpha(a),
        status=status,
        success=success,
        iterations=iterations,
        seconds=time.perf_counter() - start,
        slack=float(np.max(ev.slack)),
        kkt_residual=kkt,
        objective=ev.merit,
    )
