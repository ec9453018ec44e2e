"""Eq. 11 built as a smooth optimization problem over α* (and one slack).

Every sample throw is evaluated with its own start correction (eq. 10), so α* is optimal
for what runs. Because q_c and its derivatives do not depend on α, each throw is traced
once (:func:`catchmap.mapping.trace.trace_throw`); the desired motion is then affine in α*,
and only eq. 12's torque is nonlinear. Limits (torque, velocity, joint position) are soft:
one slack, penalized, so that a training set no α can serve still yields the best α and an
honest report of what remains violated. Gradients are exact: the desired motion is affine
in α*, and Pinocchio gives the analytical derivatives of eq. 12's torque.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from catchmap.arm.robot import Q_READY, Robot
from catchmap.mapping.mapping import Mapping
from catchmap.mapping.spec import MappingSpec, basis
from catchmap.mapping.start import start_correction
from catchmap.mapping.trace import Trace


def fit_scaling(spec: MappingSpec, traces: list[Trace]) -> MappingSpec:
    """The spec with its polynomial variables scaled to O(1) over the traces' q_c."""
    q = np.concatenate([t.q_map for t in traces])
    lo, hi = q.min(axis=0), q.max(axis=0)
    center = 0.5 * (lo + hi)
    scale = np.maximum(0.5 * (hi - lo), 0.05)
    ie = spec.elbow_slot
    center[ie] = 0.0
    scale[ie] = max(float(np.max(np.abs(q[:, ie] - spec.q_alpha))), 0.05)
    return MappingSpec(
        elbow=spec.elbow,
        q_alpha=spec.q_alpha,
        mapped=spec.mapped,
        q_nominal=spec.q_nominal,
        degree=spec.degree,
        center=tuple(float(c) for c in np.round(center, 6)),
        scale=tuple(float(c) for c in np.round(scale, 6)),
    )


@dataclass(frozen=True)
class ThrowData:
    """A trace with its monomials and start correction: the desired motion is
    ``q_d = q_off + Φ̃ α*`` (and likewise for its rates), all arrays (n, ·)."""

    trace: Trace
    phi: np.ndarray
    phi_d: np.ndarray
    phi_dd: np.ndarray
    q_c: np.ndarray
    qd_c: np.ndarray
    qdd_c: np.ndarray
    correction_P: np.ndarray
    correction_R: np.ndarray

    def corrected_alpha(self, alpha_star: np.ndarray) -> np.ndarray:
        """α of this throw after the start correction, shape (K, m)."""
        return self.correction_P @ alpha_star + self.correction_R

    def desired(self, alpha_star: np.ndarray):
        """q_d, q̇_d, q̈_d along the throw for α*, shape (n, m) each."""
        alpha = self.corrected_alpha(alpha_star)
        return (
            self.q_c + self.phi @ alpha,
            self.qd_c + self.phi_d @ alpha,
            self.qdd_c + self.phi_dd @ alpha,
        )


def prepare(
    mapping: Mapping,
    trace: Trace,
    q_start: np.ndarray = Q_READY,
    qd_start: np.ndarray | None = None,
) -> ThrowData:
    """Monomials along a trace, and its start correction from the arm's start state."""
    spec = mapping.spec
    qd_start = np.zeros(spec.m) if qd_start is None else qd_start
    phi, d1, d2 = basis(spec, trace.q_map)
    phi_d = np.einsum("nka,na->nk", d1, trace.qd_map)
    phi_dd = np.einsum("nka,na->nk", d1, trace.qdd_map) + np.einsum(
        "nkab,na,nb->nk", d2, trace.qd_map, trace.qd_map
    )
    q_c = np.array([mapping.full(q) for q in trace.q_map])
    qd_c = np.array([mapping.full(q, nominal=False) for q in trace.qd_map])
    qdd_c = np.array([mapping.full(q, nominal=False) for q in trace.qdd_map])
    # The correction is affine in α*: α = P α* + R, with P the correction of α* = I when
    # nothing is to be corrected, and R the correction of α* = 0.
    K, zero = spec.n_basis, np.zeros(spec.n_basis)
    P = start_correction(np.eye(K), phi[0], phi_d[0], zero, zero)
    R = start_correction(
        np.zeros((K, spec.m)), phi[0], phi_d[0], q_start - q_c[0], qd_start - qd_c[0]
    )
    return ThrowData(trace, phi, phi_d, phi_dd, q_c, qd_c, qdd_c, P, R)


def _stack_problem(throws: list[ThrowData], stride: int):
    """Strided samples of all throws with the affine maps q_d = q_off + Φ̃ α*."""
    parts = {key: [] for key in ("Pq", "Pqd", "Pqdd", "q", "qd", "qdd", "w")}
    for d in throws:
        n = len(d.trace.t_s)
        idx = np.unique(np.r_[np.arange(0, n, stride), n - 1])
        for key, phi, base in (
            ("q", d.phi, d.q_c),
            ("qd", d.phi_d, d.qd_c),
            ("qdd", d.phi_dd, d.qdd_c),
        ):
            parts["P" + key].append((phi @ d.correction_P)[idx])
            parts[key].append((base + phi @ d.correction_R)[idx])
        parts["w"].append(np.full(len(idx), 1.0 / (len(idx) * len(throws))))
    return {key: np.concatenate(value) for key, value in parts.items()}


def _smooth_max(x: np.ndarray, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """Log-sum-exp over the samples (axis 0), per column: an upper bound of the maximum (by
    at most log(n)/β, in practice by the log of the number of samples near it over β),
    smooth, and its weights (the softmax) for the gradient."""
    z = beta * x
    top = z.max(axis=0)
    e = np.exp(z - top)
    total = e.sum(axis=0)
    return (top + np.log(total)) / beta, e / total


class LearnProblem:
    """Eq. 11 over x = (vec α* column-major, σ): the cost Σ τᵀK_ττ + ωᵀK_ωω with
    K_τ = diag(1/τ_max²), K_ω = diag(1/ω_max²), plus an exact ℓ1 penalty on one slack σ ≥ 0
    of the limits; scaled so that the cost is 1 at α* = 0 (the penalty means the same for
    any arm).

    Each limit of each joint is enforced on a log-sum-exp of its samples over all throws, an
    upper bound of their maximum: 24 smooth constraints ``g(x) >= 0`` stand for the
    hundreds of thousands of samplewise ones. Built by :func:`build_problem`; inspect it,
    or solve it with :func:`catchmap.learning.solve.solve`.

    Attributes:
        n_alpha: number of coefficients K·m. x0: the start (α* = 0, σ = 1).
        margin: the fraction of each limit the training throws may use.
        beta: sharpness of the smooth maximum [1/limit]. slack_penalty: weight of σ.
    """

    def __init__(self, robot: Robot, spec: MappingSpec, samples: dict, margin, beta, penalty):
        self.robot, self.K, self.m = robot, spec.n_basis, spec.m
        self.samples, self.margin, self.beta, self.slack_penalty = samples, margin, beta, penalty
        self.n_alpha = self.K * self.m
        self._data = robot.model.createData()
        self._cache: dict = {}
        self._dq_da, self._dqd_da, self._dqdd_da = (
            self._kron_rows(samples[k]) for k in ("Pq", "Pqd", "Pqdd")
        )
        mid, half = 0.5 * (robot.q_max + robot.q_min), 0.5 * (robot.q_max - robot.q_min)
        self._mid, self._half = mid, half
        self.x0 = np.r_[np.zeros(self.n_alpha), 1.0]
        self.bounds = [(None, None)] * self.n_alpha + [(0.0, None)]
        self._cost_scale = 1.0
        self._cost_scale = 1.0 / self.cost(self.x0)[0]

    def alpha(self, x: np.ndarray) -> np.ndarray:
        """α* of a point x, shape (K, m)."""
        return x[: self.n_alpha].reshape(self.m, self.K).T

    def _kron_rows(self, P):
        """∂x_j/∂a for x = off + P A, a = vec(A) (column-major): shape (N, m, m K)."""
        out = np.zeros((P.shape[0], self.m, self.n_alpha))
        for j in range(self.m):
            out[:, j, j * self.K : (j + 1) * self.K] = P
        return out

    def dynamics(self, x: np.ndarray):
        """q_d, q̇_d, τ_d at every sample, shape (N, m), and ∂τ_d/∂a, shape (N, m, K m)."""
        key = x.tobytes()
        if key in self._cache:
            return self._cache[key]
        A, prob = self.alpha(x), self.samples
        q, qd, qdd = (prob[k] + prob["P" + k] @ A for k in ("q", "qd", "qdd"))
        model, data = self.robot.model, self._data
        tau = np.empty_like(q)
        dtau_da = np.empty((len(q), self.m, self.n_alpha))
        for k in range(len(q)):
            dq, dv, M = pin.computeRNEADerivatives(model, data, q[k], qd[k], qdd[k])
            tau[k] = data.tau
            M = np.triu(M) + np.triu(M, 1).T
            dtau_da[k] = dq @ self._dq_da[k] + dv @ self._dqd_da[k] + M @ self._dqdd_da[k]
        self._cache.clear()
        self._cache[key] = (q, qd, tau, dtau_da)
        return self._cache[key]

    def cost(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """E (unscaled) and its gradient in a."""
        robot = self.robot
        _, qd, tau, dtau_da = self.dynamics(x)
        w = self.samples["w"][:, None]
        tn, vn = tau / robot.tau_max, qd / robot.qd_max
        grad = np.einsum("sj,sja->a", 2 * w * tn / robot.tau_max, dtau_da)
        grad += np.einsum("sj,sja->a", 2 * w * vn / robot.qd_max, self._dqd_da)
        return float(np.sum(w * (tn**2 + vn**2))), grad

    def objective(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """The scaled cost plus the slack's penalty, and its gradient in x."""
        f, grad_a = self.cost(x)
        grad = np.full_like(x, self.slack_penalty)
        grad[: self.n_alpha] = self._cost_scale * grad_a
        penalty = self.slack_penalty * float(np.sum(x[self.n_alpha :]))
        return self._cost_scale * f + penalty, grad

    def constraints(self, x: np.ndarray, want_jac: bool = False):
        """g(x) = margin + σ − smooth max of each normalized limit >= 0, shape (6 m,), and its
        Jacobian (6 m, K m + 1) when ``want_jac``."""
        robot = self.robot
        q, qd, tau, dtau_da = self.dynamics(x)
        values = {
            "tau": (tau / robot.tau_max, robot.tau_max, dtau_da),
            "qd": (qd / robot.qd_max, robot.qd_max, self._dqd_da),
            "q": ((q - self._mid) / self._half, self._half, self._dq_da),
        }
        sigma = x[self.n_alpha]
        g, jac = [], []
        for value, scale, d_da in values.values():
            for sign in (1.0, -1.0):
                lse, soft = _smooth_max(sign * value, self.beta)
                g.append(self.margin + sigma - lse)  # >= 0, one per joint
                if want_jac:
                    # ∂lse_j/∂a = Σ_s softmax_sj · sign ∂x_sj/∂a / scale_j.
                    block = np.ones((self.m, self.n_alpha + 1))
                    block[:, : self.n_alpha] = -np.einsum("sj,sja->ja", sign * soft / scale, d_da)
                    jac.append(block)
        return np.concatenate(g), (np.vstack(jac) if want_jac else None)


def build_problem(
    mapping: Mapping,
    throws: list[ThrowData],
    stride: int = 2,
    margin: float = 0.95,
    beta: float = 100.0,
    slack_penalty: float = 10.0,
) -> LearnProblem:
    """Eq. 11 over the training throws, prepared with their start corrections.

    Args:
        stride: use every stride-th sample of the 1 kHz traces (and the catch).
        margin: the fraction of each limit the training throws may use, leaving headroom
            for throws the mapping was not trained on.
        beta: sharpness of the smooth maximum [1/limit]; it over-estimates by <= log(n)/β.
        slack_penalty: weight of the slack against the cost (scaled to 1 at α* = 0).
    """
    samples = _stack_problem(throws, stride)
    return LearnProblem(mapping.robot, mapping.spec, samples, margin, beta, slack_penalty)
