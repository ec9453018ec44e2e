"""Offline learning of the mapping's free coefficients α* (eq. 11), with SLSQP.

Every sample throw is evaluated with its own start correction (eq. 10), so α* is optimal
for what runs. Because q_c and its derivatives do not depend on α, each throw is traced
once (:func:`trace_throw`); the desired motion is then affine in α*, and only eq. 12's
torque is nonlinear. Limits (torque, velocity, joint position) are soft: one slack per
throw, penalized, so that a training set no α can serve still yields the best α and an
honest report of what remains violated. Gradients are exact: the desired motion is affine
in α*, and Pinocchio gives the analytical derivatives of eq. 12's torque.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from catchmap.mapping import Mapping, MappingSpec, Trace, basis, start_correction
from catchmap.robot import Q_READY, Robot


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


def evaluate_throw(robot: Robot, data: ThrowData, alpha_star: np.ndarray) -> ThrowReport:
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


def learn(
    mapping: Mapping,
    throws: list[ThrowData],
    stride: int = 2,
    margin: float = 0.95,
    beta: float = 100.0,
    slack_penalty: float = 10.0,
    max_iter: int = 300,
    progress: bool = False,
) -> LearnResult:
    """α* minimizing Σ τᵀK_ττ + ωᵀK_ωω under soft torque, velocity and position limits.

    Exact gradients from Pinocchio's analytical RNEA derivatives; SLSQP on α* and one slack
    (exact ℓ1 penalty, so the limits are soft). Each limit of each joint is enforced on a
    log-sum-exp of its samples over all throws, an upper bound of their maximum: 24 smooth
    constraints stand for the hundreds of thousands of samplewise ones.

    Args:
        throws: the training throws, prepared with their start corrections.
        stride: use every stride-th sample of the 1 kHz traces (and the catch).
        margin: the fraction of each limit the training throws may use, leaving headroom
            for throws the mapping was not trained on.
        beta: sharpness of the smooth maximum [1/limit]; it over-estimates by <= log(n)/β.
        slack_penalty: weight of the slack against the cost (scaled to 1 at α* = 0).
        K_τ = diag(1/τ_max²), K_ω = diag(1/ω_max²): each joint weighted by its limit.
    """
    import pinocchio as pin
    from scipy.optimize import minimize

    robot, spec = mapping.robot, mapping.spec
    K, m = spec.n_basis, spec.m
    prob = _stack_problem(throws, stride)
    N = len(prob["w"])
    mid, half = 0.5 * (robot.q_max + robot.q_min), 0.5 * (robot.q_max - robot.q_min)
    model, data = robot.model, robot.model.createData()
    cache: dict = {}

    def kron_rows(P):
        """∂x_j/∂a for x = off + P A, a = vec(A) (column-major): shape (N, m, m K)."""
        out = np.zeros((N, m, m * K))
        for j in range(m):
            out[:, j, j * K : (j + 1) * K] = P
        return out

    dq_da, dqd_da, dqdd_da = (kron_rows(prob[k]) for k in ("Pq", "Pqd", "Pqdd"))

    def evaluate(x):
        key = x.tobytes()
        if key in cache:
            return cache[key]
        A = x[: K * m].reshape(m, K).T
        q, qd, qdd = (prob[k] + prob["P" + k] @ A for k in ("q", "qd", "qdd"))
        tau = np.empty((N, m))
        dtau_da = np.empty((N, m, m * K))
        for s in range(N):
            dq, dv, M = pin.computeRNEADerivatives(model, data, q[s], qd[s], qdd[s])
            tau[s] = data.tau
            M = np.triu(M) + np.triu(M, 1).T
            dtau_da[s] = dq @ dq_da[s] + dv @ dqd_da[s] + M @ dqdd_da[s]
        cache.clear()
        cache[key] = (q, qd, tau, dtau_da)
        return cache[key]

    def cost(x):
        _, qd, tau, dtau_da = evaluate(x)
        w = prob["w"][:, None]
        tn, vn = tau / robot.tau_max, qd / robot.qd_max
        grad = np.einsum("sj,sja->a", 2 * w * tn / robot.tau_max, dtau_da)
        grad += np.einsum("sj,sja->a", 2 * w * vn / robot.qd_max, dqd_da)
        return float(np.sum(w * (tn**2 + vn**2))), grad

    x0 = np.r_[np.zeros(K * m), 1.0]
    # The cost is scaled to 1 at α* = 0, so that the slack penalty means the same for any arm.
    cost_scale = 1.0 / cost(x0)[0]

    def objective(x):
        f, grad_a = cost(x)
        grad = np.full_like(x, slack_penalty)
        grad[: K * m] = cost_scale * grad_a
        return cost_scale * f + slack_penalty * float(np.sum(x[K * m :])), grad

    limits = (("tau", robot.tau_max, None), ("qd", robot.qd_max, dqd_da), ("q", half, dq_da))

    def constraints(x, want_jac):
        q, qd, tau, dtau_da = evaluate(x)
        values = {"tau": tau / robot.tau_max, "qd": qd / robot.qd_max, "q": (q - mid) / half}
        sigma = x[K * m]
        g, jac = [], []
        for name, scale, deriv in limits:
            d_da = dtau_da if deriv is None else deriv
            for sign in (1.0, -1.0):
                lse, soft = _smooth_max(sign * values[name], beta)
                g.append(margin + sigma - lse)  # >= 0, one per joint
                if want_jac:
                    # ∂lse_j/∂a = Σ_s softmax_sj · sign ∂x_sj/∂a / scale_j.
                    block = np.ones((m, K * m + 1))
                    block[:, : K * m] = -np.einsum("sj,sja->ja", sign * soft / scale, d_da)
                    jac.append(block)
        return np.concatenate(g), (np.vstack(jac) if want_jac else None)

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=max_iter, desc="learning α*", unit="it", leave=False)
    start = time.perf_counter()
    result = minimize(
        objective,
        x0,
        jac=True,
        method="SLSQP",
        bounds=[(None, None)] * (K * m) + [(0.0, None)],
        constraints=[
            {
                "type": "ineq",
                "fun": lambda x: constraints(x, False)[0],
                "jac": lambda x: constraints(x, True)[1],
            }
        ],
        options={"maxiter": max_iter, "ftol": 1e-7},
        callback=(lambda _: bar.update(1)) if bar is not None else None,
    )
    seconds = time.perf_counter() - start
    if bar is not None:
        bar.close()
    x = result.x
    return LearnResult(
        alpha=x[: K * m].reshape(m, K).T,
        status=str(result.message),
        success=bool(result.success),
        iterations=int(result.nit),
        seconds=seconds,
        slack=max(float(x[K * m]), 0.0),
    )


@dataclass(frozen=True)
class LearnConfig:
    """What `catchmap learn` does by default: the paper's scenario, seeded.

    Attributes:
        profile: arm profile. n_train, seed: training throws (generated, unless given).
        n_heldout, heldout_seed: held-out throws, another seed, for the report.
        degree: polynomial order N. stride, margin, max_iter: see :func:`learn`.
        exclude_ratio: a training throw whose unoptimized motion (α* = 0 with its start
            correction) needs more than this multiple of a limit is reported, not learned.
    """

    profile: str = "highspeed"
    n_train: int = 100
    seed: int = 1
    n_heldout: int = 200
    heldout_seed: int = 1001
    degree: int = 4
    stride: int = 4
    margin: float = 0.95
    max_iter: int = 150
    exclude_ratio: float = 3.0


def _trace_all(mapping, throws, fast, desc, progress):
    from catchmap.ball import flight_states
    from catchmap.errors import UnreachableThrow
    from catchmap.mapping import trace_throw

    iterator = throws
    if progress:
        from tqdm import tqdm

        iterator = tqdm(throws, desc=desc, unit="throw", leave=False)
    traces, skipped = [], []
    for throw in iterator:
        try:
            traces.append(trace_throw(mapping, flight_states(throw), throw.name, fast=fast))
        except UnreachableThrow as exc:
            skipped.append(str(exc))
    return traces, skipped


def _summarize(robot, datas, alpha):
    zero = np.zeros_like(alpha)
    reps = [evaluate_throw(robot, d, alpha) for d in datas]
    reps0 = [evaluate_throw(robot, d, zero) for d in datas]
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


def learn_mapping(config: LearnConfig = LearnConfig(), train_throws=None, progress: bool = False):
    """The whole learning: trace, scale, correct, optimize α*, and report.

    Args:
        train_throws: throws to learn from (e.g. recorded ones); default: ``n_train``
            generated throws of seed ``seed``.

    Returns:
        the :class:`LearnedMapping` and a JSON-ready summary (``train``, ``heldout``,
        ``seconds``, solver status).
    """
    from catchmap.ball import generate_throws
    from catchmap.errors import CatchmapError
    from catchmap.fast import FastTrace
    from catchmap.mapping_file import LearnedMapping
    from catchmap.robot import model_hash

    start = time.perf_counter()
    robot = Robot(config.profile)
    mapping = Mapping(robot, MappingSpec(degree=config.degree))
    fast = FastTrace(mapping)
    if train_throws is None:
        train_throws = generate_throws(config.n_train, seed=config.seed, robot=robot)
        train_source = {"generated": True, "n": config.n_train, "seed": config.seed}
    else:
        train_source = {"generated": False, "names": [t.name for t in train_throws]}
    traces, skipped = _trace_all(mapping, train_throws, fast, "tracing throws", progress)
    if len(traces) < 3:
        raise CatchmapError(
            f"only {len(traces)} of {len(train_throws)} training throws reach the catching "
            "surface; give throws that fly toward the arm"
        )
    mapping = Mapping(robot, fit_scaling(mapping.spec, traces))
    datas = [prepare(mapping, t) for t in traces]

    # A throw whose start correction alone asks several times a limit (a ball first seen
    # close to the catching surface) would take the one slack for itself and leave the
    # others unoptimized: such throws are reported, not learned from.
    def demand(d: ThrowData) -> float:
        report = evaluate_throw(robot, d, mapping.zero_alpha())
        return float(max(np.max(report.peak_tau), np.max(report.peak_qd)))

    hopeless = [d for d in datas if demand(d) > config.exclude_ratio]
    learned_from = [d for d in datas if not any(d is h for h in hopeless)]
    if len(learned_from) < 3:
        raise CatchmapError(
            f"only {len(learned_from)} training throws can be brought near the limits; give "
            "throws first seen farther from the arm"
        )
    result = learn(
        mapping,
        learned_from,
        stride=config.stride,
        margin=config.margin,
        max_iter=config.max_iter,
        progress=progress,
    )
    summary = {
        "profile": config.profile,
        "solver": {
            "method": "SLSQP",
            "status": result.status,
            "success": result.success,
            "iterations": result.iterations,
            "seconds": round(result.seconds, 3),
            "slack": result.slack,
        },
        "train": {
            **_summarize(robot, datas, result.alpha),
            "skipped": skipped,
            "excluded": [
                f"{d.trace.name}: its start correction alone needs more than "
                f"{config.exclude_ratio:g}x a limit"
                for d in hopeless
            ],
        },
    }
    if config.n_heldout > 0:
        held = generate_throws(config.n_heldout, seed=config.heldout_seed, robot=robot)
        held_traces, held_skipped = _trace_all(mapping, held, fast, "held-out throws", progress)
        held_datas = [prepare(mapping, t) for t in held_traces]
        summary["heldout"] = {
            **_summarize(robot, held_datas, result.alpha),
            "seed": config.heldout_seed,
            "skipped": held_skipped,
        }
    summary["seconds"] = round(time.perf_counter() - start, 3)
    meta = {
        "weights": "K_tau = diag(1/tau_max^2), K_omega = diag(1/omega_max^2)",
        "start_state": {"q": Q_READY.tolist(), "qd": [0.0] * robot.nq},
        "training": {**train_source, "stride": config.stride, "margin": config.margin},
        "summary": summary,
    }
    learned = LearnedMapping(
        mapping.spec, result.alpha, config.profile, model_hash(robot.urdf_path), meta
    )
    return learned, summary
