"""The direct visual-motor mapping q_d = f(r_o) of Namiki and Ishikawa (§2, eqs. 1-10).

``f(r_o) = q_c + b(q_c)`` with ``q_c = l_c^{-1}(r_o)`` (DESIGN §1): ``l_c`` is the catch point
with the elbow joint ``i`` linearized about the catching angle ``q_alpha``, and ``b`` a
polynomial that vanishes with its gradient on ``q_i = q_alpha``. On that surface the mapping
equals inverse kinematics, so hand and ball meet in position and velocity, whatever the
polynomial's coefficients ``alpha`` are.

This module is the reference implementation (NumPy and Pinocchio); ``catchmap.fast`` is
the same mapping as generated C for the control cycle.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from catchmap.ball import FlightStates
from catchmap.errors import InvalidParameter, MappingError, UnreachableThrow
from catchmap.robot import Robot


@dataclass(frozen=True)
class MappingSpec:
    """The structure of a mapping (everything but the learned coefficients).

    Attributes:
        elbow: index (0-based) of the elbow-like joint i; default joint 4.
        q_alpha: catching angle of the elbow in [rad].
        mapped: indices of the three joints solved for in q_c (``elbow`` among them, and
            the others before it in the chain); the rest stay at ``q_nominal``.
        q_nominal: values of the joints that are not mapped in [rad], shape (m,).
        degree: N, the polynomial's order; monomials have total exponent <= N - 2 before
            the factor (q_i - q_alpha)^2.
        center, scale: the polynomial's variables are (q_j - center_j) / scale_j for the
            mapped joints j != i and (q_i - q_alpha) / scale_i for the elbow, so that all
            are O(1) over the region throws cover; one entry per mapped joint [rad].
    """

    elbow: int = 3
    q_alpha: float = np.pi / 2
    mapped: tuple[int, ...] = (0, 1, 3)
    q_nominal: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    degree: int = 4
    center: tuple[float, ...] = (0.0, 0.5, 0.0)
    scale: tuple[float, ...] = (0.5, 0.7, 8.0)
    exponents: tuple[tuple[int, ...], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        m = len(self.q_nominal)
        if len(self.mapped) != 3 or len(set(self.mapped)) != 3:
            raise InvalidParameter("a mapping solves for exactly three distinct joints")
        if self.elbow not in self.mapped or not all(0 <= j < m for j in self.mapped):
            raise InvalidParameter("the elbow joint must be one of the mapped joints")
        if any(j > self.elbow for j in self.mapped):
            raise InvalidParameter("mapped joints must come before the elbow in the chain")
        if self.degree < 2:
            raise InvalidParameter(f"polynomial degree N must be >= 2, got {self.degree}")
        if len(self.center) != 3 or len(self.scale) != 3 or min(self.scale) <= 0:
            raise InvalidParameter("center and scale need one entry per mapped joint, scale > 0")
        n_var = len(self.mapped)
        exps = [
            e
            for total in range(self.degree - 1)
            for e in itertools.product(range(total + 1), repeat=n_var)
            if sum(e) == total
        ]
        object.__setattr__(self, "exponents", tuple(exps))

    @property
    def m(self) -> int:
        """Number of arm joints."""
        return len(self.q_nominal)

    @property
    def n_basis(self) -> int:
        """Number of monomials K; the coefficients alpha form a (K, m) matrix."""
        return len(self.exponents)

    @property
    def elbow_slot(self) -> int:
        """Position of the elbow among the mapped joints."""
        return self.mapped.index(self.elbow)


def basis(spec: MappingSpec, q_mapped: np.ndarray):
    """Monomials φ(q) of eq. 9 with their first and second derivatives.

    Args:
        q_mapped: the mapped joints' angles in [rad], shape (..., 3).

    Returns:
        φ of shape (..., K), ∂φ/∂q of shape (..., K, 3) and ∂²φ/∂q² of shape (..., K, 3, 3),
        with q the mapped joints (not the scaled variables).
    """
    ie = spec.elbow_slot
    offset = np.array(spec.center, dtype=float)
    offset[ie] = spec.q_alpha
    scale = np.asarray(spec.scale, dtype=float)
    x = ((np.asarray(q_mapped, dtype=float) - offset) / scale)[..., None, :]  # (..., 1, 3)
    powers = np.array(spec.exponents, dtype=float)
    powers[:, ie] += 2.0

    def pw(p):
        """x**p, and 0 where p < 0 (the derivative of a constant)."""
        return np.where(p >= 0, x ** np.maximum(p, 0), 0.0)

    t0, t1, t2 = pw(powers), powers * pw(powers - 1), powers * (powers - 1) * pw(powers - 2)
    n = powers.shape[1]
    phi = np.prod(t0, axis=-1)
    d1 = np.empty((*phi.shape, n))
    d2 = np.empty((*phi.shape, n, n))
    for a in range(n):
        for b in range(n):
            factors = [t0[..., c] for c in range(n) if c not in (a, b)]
            rest = np.prod(factors, axis=0) if factors else np.ones_like(phi)
            if a == b:
                d2[..., a, a] = t2[..., a] * rest / scale[a] ** 2
                d1[..., a] = t1[..., a] * rest / scale[a]
            else:
                d2[..., a, b] = t1[..., a] * t1[..., b] * rest / (scale[a] * scale[b])
    return phi, d1, d2


class LinearizedKinematics:
    """``l_c`` (eq. 6) and its derivatives, from Pinocchio.

    With the elbow locked at q_alpha, ``l(q̃)`` is a point ``c`` fixed in the frame of the
    elbow's parent link, and ``∂l/∂q_i`` is ``axis × (c − o)`` about the elbow axis: so
    ``l_c`` is the point ``c + s (axis × (c − o))`` of that link, moving in it linearly with
    ``s = q_i − q_alpha``. Its Jacobian and ``J̇_c q̇_c`` are those of a point of the locked
    arm, plus the terms of its motion in the link.
    """

    def __init__(self, robot: Robot, spec: MappingSpec) -> None:
        self.robot, self.spec = robot, spec
        model = robot.model
        elbow_joint = spec.elbow + 1  # Pinocchio joint ids start after the universe
        q_ref = np.array(spec.q_nominal, dtype=float)
        q_ref[spec.elbow] = spec.q_alpha
        self.model = pin.buildReducedModel(model, [elbow_joint], q_ref)
        self.data = self.model.createData()
        self.frame = self.model.getFrameId(model.frames[robot.catch_frame].name)
        placement = self.model.frames[self.frame].placement
        self._rotation = placement.rotation.copy()
        self.c = placement.translation.copy()
        if self.model.frames[self.frame].parentJoint != model.parents[elbow_joint]:
            raise InvalidParameter("the catch point must hang from the elbow's link")
        elbow_in_parent = model.jointPlacements[elbow_joint]
        axis = elbow_in_parent.rotation[:, 2]
        self.w = np.cross(axis, self.c - elbow_in_parent.translation)
        # Joints of the locked model: every joint but the elbow, in order.
        self.kept = [j for j in range(spec.m) if j != spec.elbow]
        self.slots = [self.kept.index(j) if j != spec.elbow else None for j in spec.mapped]

    def _locked_q(self, q_mapped: np.ndarray) -> tuple[np.ndarray, float]:
        q = np.array(self.spec.q_nominal, dtype=float)
        q[list(self.spec.mapped)] = q_mapped
        return q[self.kept], float(q[self.spec.elbow] - self.spec.q_alpha)

    def _place_point(self, s: float) -> None:
        self.model.frames[self.frame].placement = pin.SE3(self._rotation, self.c + s * self.w)

    def position(self, q_mapped: np.ndarray) -> np.ndarray:
        """l_c(q) in the world frame [m], shape (3,)."""
        q, s = self._locked_q(q_mapped)
        self._place_point(s)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.frame].translation.copy()

    def jacobian(self, q_mapped: np.ndarray) -> np.ndarray:
        """J_c = ∂l_c/∂q over the mapped joints [m/rad], shape (3, 3)."""
        q, s = self._locked_q(q_mapped)
        self._place_point(s)
        J = pin.computeFrameJacobian(self.model, self.data, q, self.frame, pin.LOCAL_WORLD_ALIGNED)
        R_link = self.data.oMf[self.frame].rotation @ self._rotation.T
        cols = [J[:3, slot] if slot is not None else R_link @ self.w for slot in self.slots]
        return np.column_stack(cols)

    def jdot_qdot(self, q_mapped: np.ndarray, qd_mapped: np.ndarray) -> np.ndarray:
        """J̇_c q̇_c: acceleration of l_c at q̈ = 0 [m/s²], shape (3,)."""
        q, s = self._locked_q(q_mapped)
        v = np.zeros(self.model.nv)
        s_dot = 0.0
        for j, slot, rate in zip(self.spec.mapped, self.slots, qd_mapped, strict=True):
            if j == self.spec.elbow:
                s_dot = float(rate)
            else:
                v[slot] = rate
        self._place_point(s)
        pin.forwardKinematics(self.model, self.data, q, v, np.zeros(self.model.nv))
        pin.updateFramePlacements(self.model, self.data)
        a_point = pin.getFrameClassicalAcceleration(
            self.model, self.data, self.frame, pin.LOCAL_WORLD_ALIGNED
        ).linear
        omega = pin.getFrameVelocity(
            self.model, self.data, self.frame, pin.LOCAL_WORLD_ALIGNED
        ).angular
        R_link = self.data.oMf[self.frame].rotation @ self._rotation.T
        # A point moving in a rotating link: Coriolis 2 ω × (R ẋ) with ẋ = ṡ w, ẍ = 0.
        return a_point + 2.0 * np.cross(omega, R_link @ self.w) * s_dot


@dataclass(frozen=True)
class MappingState:
    """The mapping evaluated at one ball state.

    Attributes:
        q, qd, qdd: desired joint angles [rad], velocities [rad/s], accelerations [rad/s²].
        tau: desired torque of eq. 12 [N m]. All of shape (m,).
        q_c, qd_c, qdd_c: q_c = l_c^{-1}(r_o) and its time derivatives, shape (m,).
        phi, phi_d: the monomials and their time derivative at q_c, shape (K,).
        residual: |l_c(q_c) − r_o| [m] of the solve.
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    q_c: np.ndarray
    qd_c: np.ndarray
    qdd_c: np.ndarray
    phi: np.ndarray
    phi_d: np.ndarray
    phi_dd: np.ndarray
    residual: float


class Mapping:
    """The mapping f of one arm: solve, derivatives, the free term and eq. 12's torque.

    Args:
        robot: the arm (its profile's armature enters τ_d).
        spec: the mapping's structure.
    """

    def __init__(self, robot: Robot, spec: MappingSpec | None = None) -> None:
        self.robot = robot
        self.spec = spec or MappingSpec()
        if self.spec.m != robot.nq:
            raise InvalidParameter(f"mapping has {self.spec.m} joints, the arm {robot.nq}")
        self.kin = LinearizedKinematics(robot, self.spec)
        self.mapped = np.array(self.spec.mapped)
        # The catch pose on the catching surface where continuation starts (s = 0).
        self.q_surface = np.array(
            [
                self.spec.center[k] if j != self.spec.elbow else self.spec.q_alpha
                for k, j in enumerate(self.spec.mapped)
            ]
        )

    def s(self, q_mapped: np.ndarray) -> float:
        """s = q_c,i − q_alpha [rad]: negative far away, 0 on the catching surface."""
        return float(q_mapped[self.spec.elbow_slot] - self.spec.q_alpha)

    def full(self, q_mapped: np.ndarray, nominal: bool = True) -> np.ndarray:
        """All m joints from the mapped ones: the rest at nominal (or 0, for rates)."""
        q = np.array(self.spec.q_nominal, dtype=float) if nominal else np.zeros(self.spec.m)
        q[self.mapped] = q_mapped
        return q

    def solve(
        self,
        r_world: np.ndarray,
        q_warm: np.ndarray | None = None,
        tol_m: float = 1e-12,
        max_iter: int = 30,
    ) -> tuple[np.ndarray, float]:
        """q_c over the mapped joints with l_c(q_c) = r_o, by Newton from a warm start.

        Without a warm start, continuation from the catching surface out to r_o along a
        straight line keeps the solution on the branch where s rises monotonically to 0.

        Returns:
            q_c over the mapped joints [rad], shape (3,), and the residual [m].

        Raises:
            MappingError: r_o is not finite, or Newton did not converge.
        """
        r = np.asarray(r_world, dtype=float)
        if r.shape != (3,) or not np.all(np.isfinite(r)):
            raise MappingError(f"ball position must be 3 finite numbers, got {r!r}")
        if q_warm is None:
            q = self.q_surface.copy()
            start = self.kin.position(q)
            for lam in np.linspace(0.0, 1.0, 41)[1:]:
                q = self._newton(start + lam * (r - start), q, 1e-9, 8)[0]
        else:
            q = np.array(q_warm, dtype=float)
        q, residual = self._newton(r, q, tol_m, max_iter)
        if not residual <= max(tol_m, 1e-9):
            raise MappingError(
                f"l_c^-1 did not converge for r_o = {np.round(r, 4)} (residual {residual:.2e} m)"
            )
        return q, residual

    def _newton(self, r, q, tol, max_iter):
        residual = np.inf
        for _ in range(max_iter):
            err = self.kin.position(q) - r
            residual = float(np.linalg.norm(err))
            if residual <= tol:
                break
            q = q - np.linalg.solve(self.kin.jacobian(q), err)
        return q, residual

    def evaluate(
        self,
        alpha: np.ndarray,
        r: np.ndarray,
        rd: np.ndarray,
        rdd: np.ndarray,
        q_warm: np.ndarray | None = None,
    ) -> MappingState:
        """(r_o, ṙ_o, r̈_o) → (q_d, q̇_d, q̈_d, τ_d) (eqs. 4, 12, DESIGN §1).

        Args:
            alpha: the polynomial's coefficients, shape (K, m).
            r, rd, rdd: ball position [m], velocity [m/s], acceleration [m/s²], shape (3,).
            q_warm: the previous cycle's q_c over the mapped joints, shape (3,).
        """
        q_map, residual = self.solve(r, q_warm)
        for name, value in (("velocity", rd), ("acceleration", rdd)):
            if not np.all(np.isfinite(value)):
                raise MappingError(f"ball {name} must be finite, got {value!r}")
        J = self.kin.jacobian(q_map)
        qd_map = np.linalg.solve(J, rd)
        qdd_map = np.linalg.solve(J, rdd - self.kin.jdot_qdot(q_map, qd_map))
        phi, d1, d2 = basis(self.spec, q_map)
        phi_d = d1 @ qd_map
        phi_dd = d1 @ qdd_map + np.einsum("kab,a,b->k", d2, qd_map, qd_map)
        q_c, qd_c = self.full(q_map), self.full(qd_map, nominal=False)
        qdd_c = self.full(qdd_map, nominal=False)
        q = q_c + alpha.T @ phi
        qd = qd_c + alpha.T @ phi_d
        qdd = qdd_c + alpha.T @ phi_dd
        tau = self.robot.inverse_dynamics(q, qd, qdd)
        return MappingState(q, qd, qdd, tau, q_c, qd_c, qdd_c, phi, phi_d, phi_dd, residual)

    def zero_alpha(self) -> np.ndarray:
        """α = 0: the mapping without free term, shape (K, m)."""
        return np.zeros((self.spec.n_basis, self.spec.m))


def start_correction(
    alpha_star: np.ndarray,
    phi0: np.ndarray,
    phi_d0: np.ndarray,
    q_err0: np.ndarray,
    qd_err0: np.ndarray,
    weights: np.ndarray | None = None,
) -> np.ndarray:
    """The minimum-(weighted-)norm α meeting start continuity (eqs. 7, 10; DESIGN §1).

    ``b(q_c(t0)) = q(t0) − q_c(t0)`` and ``ḃ(t0) = q̇(t0) − q̇_c(t0)``: for each joint j,
    ``[φ0; φ̇0] α_j = [q_err_j; qd_err_j]``, and
    ``α = α* + W⁻¹Cᵀ(C W⁻¹ Cᵀ)⁻¹(d − C α*)``.

    Args:
        alpha_star: the learned coefficients, shape (K, m).
        phi0, phi_d0: monomials and their rate at t0, shape (K,).
        q_err0, qd_err0: q(t0) − q_c(t0) [rad] and q̇(t0) − q̇_c(t0) [rad/s], shape (m,).
        weights: diagonal of W, shape (K,) (default all ones).

    Returns:
        the corrected coefficients, shape (K, m).
    """
    C = np.vstack([phi0, phi_d0])  # (2, K)
    w_inv = np.ones(C.shape[1]) if weights is None else 1.0 / np.asarray(weights, float)
    gram = (C * w_inv) @ C.T
    if np.linalg.cond(gram) > 1e12:
        raise MappingError("start correction is singular: the ball starts on the catching surface")
    d = np.vstack([q_err0, qd_err0])  # (2, m)
    return alpha_star + (w_inv[:, None] * C.T) @ np.linalg.solve(gram, d - C @ alpha_star)


@dataclass(frozen=True)
class Trace:
    """q_c = l_c^{-1}(r_o) along one throw, from the motion start to the catch.

    Attributes:
        name: the throw's label.
        t_s: sample times [s], shape (n,); the last sample is the first with s >= 0.
        q_map, qd_map, qdd_map: q_c over the mapped joints and its time derivatives,
            shape (n, 3) each.
        t_catch_s: when s crosses 0 (interpolated) [s].
        r_catch, v_catch: ball position [m] and velocity [m/s] at the catch, shape (3,).
        qd_catch: joint speed the catch requires, J_c^-1 ṙ_o at the crossing [rad/s],
            over all m joints (independent of α).
        monotonic: whether s rose monotonically (the right branch of l_c^-1).
    """

    name: str
    t_s: np.ndarray
    q_map: np.ndarray
    qd_map: np.ndarray
    qdd_map: np.ndarray
    t_catch_s: float
    r_catch: np.ndarray
    v_catch: np.ndarray
    qd_catch: np.ndarray
    monotonic: bool


def trace_throw(mapping: Mapping, states: FlightStates, name: str = "", fast=None) -> Trace:
    """Solve q_c along a throw until the ball crosses the catching surface.

    The first sample is solved by continuation from the catching surface, each next one by
    Newton from the previous solution (with ``fast``, a :class:`catchmap.fast.FastTrace`
    of the same mapping, in compiled code; a residual above 1e-9 m falls back to the
    reference).

    Raises:
        UnreachableThrow: the ball never reaches the catching surface.
    """
    ie = mapping.spec.elbow_slot
    q_warm = None
    qs, qds, qdds = [], [], []
    for k in range(len(states.t_s)):
        if (
            fast is not None
            and q_warm is not None
            and fast(states.p[k], states.v[k], states.a[k], q_warm) <= 1e-9
        ):
            q, qd, qdd = fast.q.copy(), fast.qd.copy(), fast.qdd.copy()
        else:
            q, _ = mapping.solve(states.p[k], q_warm)
            J = mapping.kin.jacobian(q)
            qd = np.linalg.solve(J, states.v[k])
            qdd = np.linalg.solve(J, states.a[k] - mapping.kin.jdot_qdot(q, qd))
        qs.append(q), qds.append(qd), qdds.append(qdd)
        q_warm = q
        if q[ie] >= mapping.spec.q_alpha:
            break
    else:
        raise UnreachableThrow(
            f"throw {name!r}: the ball never reaches the catching surface (s stays below 0)"
        )
    if len(qs) < 2:
        raise UnreachableThrow(f"throw {name!r} starts on or inside the catching surface")
    q_map, qd_map, qdd_map = np.array(qs), np.array(qds), np.array(qdds)
    n = len(q_map)
    s = q_map[:, ie] - mapping.spec.q_alpha
    u = -s[-2] / (s[-1] - s[-2])
    t_catch = float(states.t_s[n - 2] + u * (states.t_s[n - 1] - states.t_s[n - 2]))
    r_catch = states.p[n - 2] + u * (states.p[n - 1] - states.p[n - 2])
    v_catch = states.v[n - 2] + u * (states.v[n - 1] - states.v[n - 2])
    q_c_catch, _ = mapping.solve(r_catch, q_map[-1])
    qd_catch = mapping.full(
        np.linalg.solve(mapping.kin.jacobian(q_c_catch), v_catch), nominal=False
    )
    return Trace(
        name,
        states.t_s[:n].copy(),
        q_map,
        qd_map,
        qdd_map,
        t_catch,
        r_catch,
        v_catch,
        qd_catch,
        bool(np.all(np.diff(s) > 0)),
    )


@dataclass(frozen=True)
class Feasibility:
    """Whether the arm can velocity-match a throw at all (DESIGN §1).

    At the catch the mapping equals inverse kinematics, so the joint velocity there is
    J_c^-1 ṙ_o whatever α is: no learning can lower it.

    Attributes:
        qd_catch: joint velocity the catch requires [rad/s], shape (m,).
        ratio: |qd_catch| / ω_max per joint [-], shape (m,).
        feasible: every ratio <= 1.
        t_catch_s, r_catch: when and where the ball crosses the catching surface.
    """

    qd_catch: np.ndarray
    ratio: np.ndarray
    feasible: bool
    t_catch_s: float
    r_catch: np.ndarray

    def line(self) -> str:
        """One line for reports."""
        verdict = "feasible" if self.feasible else "NOT feasible for any mapping"
        speeds = ", ".join(f"{v:.1f}" for v in np.abs(self.qd_catch))
        ratios = ", ".join(f"{r:.2f}" for r in self.ratio)
        return f"catch needs |q̇| = ({speeds}) rad/s = ({ratios}) of the speed limits: {verdict}"


def catch_feasibility(mapping: Mapping, states: FlightStates, name: str = "") -> Feasibility:
    """The joint velocity a throw's catch requires, against the arm's velocity limits."""
    trace = trace_throw(mapping, states, name)
    ratio = np.abs(trace.qd_catch) / mapping.robot.qd_max
    return Feasibility(
        trace.qd_catch, ratio, bool(np.all(ratio <= 1.0)), trace.t_catch_s, trace.r_catch
    )
