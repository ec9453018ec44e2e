"""Eq. 11 built as an optimization problem over α*, with its limits sample by sample.

Every sample throw is evaluated with its own start correction (eq. 10), so α* is optimal
for what runs. Because q_c and its derivatives do not depend on α, each throw is traced
once (:func:`catchmap.mapping.trace.trace_throw`); the desired motion is then affine in α*,
and only eq. 12's torque is nonlinear. The limits (torque, velocity, joint position) hold
at every sample, and are soft: one slack per limit and joint, penalized, so that a limit no
α can meet (the joint speed at the catch, DESIGN §1) yields the best α under the others and
an honest report of what remains violated. Gradients are exact: the desired motion is
affine in α*, and eq. 12's torque is differentiated by CasADi
(:class:`catchmap.learning.dynamics.BatchDynamics`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from catchmap.arm.robot import Q_READY, Robot
from catchmap.learning.dynamics import BatchDynamics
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


KINDS = ("tau", "qd", "q")


@dataclass(frozen=True)
class Evaluation:
    """The problem at one α*: every limit at every sample, the cost, their derivatives.

    Attributes:
        values: each limit's quantity as a fraction of it, shape (N, 3, m): τ/τ_max,
            q̇/ω_max and (q − mid)/half-range, in the order of :data:`KINDS`.
        dtau: ∂(τ/τ_max)/∂a, shape (N, m, K m) (the other kinds are affine in a: see
            :meth:`LearnProblem.jacobian_rows`).
        cost: E scaled to 1 at α* = 0. grad: ∂cost/∂a, shape (K m,).
        gauss_newton: the Gauss-Newton Hessian of the cost, 2 Σ w ∂vᵀ∂v over the torque and
            speed terms, shape (K m, K m) (exact for the speed terms, which are affine).
        slack: the smallest slack that makes every sample feasible, per limit and joint,
            shape (3, m): max(0, max_s |value| − margin).
        merit: the objective, cost + slack_penalty · Σ slack.
    """

    values: np.ndarray
    dtau: np.ndarray
    cost: float
    grad: np.ndarray
    gauss_newton: np.ndarray
    slack: np.ndarray
    merit: float


class LearnProblem:
    """Eq. 11 over a = vec α* (column-major) and one slack σ ≥ 0 per limit and joint:

    minimize  E(a)/E(0) + ρ Σ σ   subject to  |v_s(a)| ≤ margin + σ  at every sample s,

    with E = Σ w (τᵀK_ττ + ωᵀK_ωω), K_τ = diag(1/τ_max²), K_ω = diag(1/ω_max²), and v the
    torque, speed and joint position as fractions of their limits. The slack is an exact
    ℓ1 penalty: where the limits can be met it is 0 at the optimum (for ρ above the
    multipliers), where they cannot it measures what remains. Built by
    :func:`build_problem`; inspect it, or solve it with
    :func:`catchmap.learning.solve.solve`.

    Attributes:
        n_alpha: number of coefficients K·m. x0: the start, α* = 0.
        margin: the fraction of each limit the training throws may use.
        slack_penalty: ρ, the weight of each slack against the scaled cost.
        n_samples: N, the samples over all training throws.
    """

    def __init__(self, robot: Robot, spec: MappingSpec, samples: dict, margin, penalty):
        self.robot, self.K, self.m = robot, spec.n_basis, spec.m
        self.samples, self.margin, self.slack_penalty = samples, margin, penalty
        self.n_alpha = self.K * self.m
        self.n_samples = len(samples["w"])
        self.x0 = np.zeros(self.n_alpha)
        self._dynamics = BatchDynamics(robot)
        mid, half = 0.5 * (robot.q_max + robot.q_min), 0.5 * (robot.q_max - robot.q_min)
        self._scale = np.stack([robot.tau_max, robot.qd_max, half])  # (3, m)
        self._offset = np.stack([np.zeros(self.m), np.zeros(self.m), mid])
        self._P = np.stack([samples["Pq"], samples["Pqd"], samples["Pqdd"]], axis=1)  # (N,3,K)
        self._last: tuple[bytes, Evaluation] | None = None
        self._cost_scale, self._speed_hessian = 1.0, 0.0
        self._cost_scale = 1.0 / self.evaluate(self.x0).cost
        self._last = None
        # The speed terms of the Gauss-Newton Hessian are constant: one block per joint.
        Pw = self._P[:, 1] * np.sqrt(2.0 * self._cost_scale * samples["w"])[:, None]
        block = np.einsum("sk,sl->kl", Pw, Pw)
        self._speed_hessian = np.kron(np.diag(1.0 / robot.qd_max**2), block)

    def alpha(self, a: np.ndarray) -> np.ndarray:
        """α* of a point a, shape (K, m)."""
        return a[: self.n_alpha].reshape(self.m, self.K).T

    def desired(self, a: np.ndarray):
        """q_d, q̇_d, q̈_d at every sample for a, shape (N, m) each."""
        A, s = self.alpha(a), self.samples
        return tuple(s[k] + s["P" + k] @ A for k in ("q", "qd", "qdd"))

    def jacobian_rows(self, ev: Evaluation, s, kind, joint) -> np.ndarray:
        """∂value/∂a of the constraints (sample s, kind, joint), shape (len(s), K m)."""
        rows = ev.dtau[s, joint].copy()
        affine = kind > 0
        rows[affine] = 0.0
        for j in range(self.m):
            on = affine & (joint == j)
            rows[on, j * self.K : (j + 1) * self.K] = (
                self._P[s[on], 2 - kind[on]] / self._scale[kind[on], j][:, None]
            )
        return rows

    def linearize(self, ev: Evaluation, d: np.ndarray) -> np.ndarray:
        """values + ∂values/∂a · d at every sample, shape (N, 3, m)."""
        D = self.alpha(d)
        out = ev.values.copy()
        out[:, 0] += ev.dtau @ d
        out[:, 1] += self.samples["Pqd"] @ D / self._scale[1]
        out[:, 2] += self.samples["Pq"] @ D / self._scale[2]
        return out

    def evaluate(self, a: np.ndarray) -> Evaluation:
        """The problem at a (the last evaluation is kept)."""
        key = a.tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        q, qd, qdd = self.desired(a)
        tau, jac = self._dynamics(q, qd, qdd)  # jac (N, torque, wrt, joint)
        tau_max = self.robot.tau_max
        dtau = np.matmul(jac.transpose(0, 1, 3, 2), self._P[:, None])  # (N, i, j, K)
        dtau = dtau.reshape(self.n_samples, self.m, self.n_alpha) / tau_max[:, None]
        values = (np.stack([tau, qd, q], axis=1) - self._offset) / self._scale
        weight = self._cost_scale * self.samples["w"][:, None]
        cost = float(np.sum(weight * (values[:, 0] ** 2 + values[:, 1] ** 2)))
        grad = 2.0 * np.einsum("si,sia->a", weight * values[:, 0], dtau)
        speed = weight * values[:, 1] / self._scale[1]
        grad += 2.0 * np.einsum("sj,sk->jk", speed, self._P[:, 1]).ravel()
        rows = (np.sqrt(2.0 * weight)[..., None] * dtau).reshape(-1, self.n_alpha)
        hessian = np.einsum("ra,rb->ab", rows, rows) + self._speed_hessian
        slack = np.maximum(np.max(np.abs(values), axis=0) - self.margin, 0.0)
        merit = cost + self.slack_penalty * float(np.sum(slack))
        evaluation = Evaluation(values, dtau, cost, grad, hessian, slack, merit)
        self._last = (key, evaluation)
        return evaluation


def build_problem(
    mapping: Mapping,
    throws: list[ThrowData],
    stride: int = 2,
    margin: float = 0.95,
    slack_penalty: float = 10.0,
) -> LearnProblem:
    """Eq. 11 over the training throws, prepared with their start corrections.

    Args:
        stride: use every stride-th sample of the 1 kHz traces (and the catch).
        margin: the fraction of each limit the training throws may use, leaving headroom
            for throws the mapping was not trained on.
        slack_penalty: weight of each slack against the cost (scaled to 1 at α* = 0).
    """
    samples = _stack_problem(throws, stride)
    return LearnProblem(mapping.robot, mapping.spec, samples, margin, slack_penalty)
