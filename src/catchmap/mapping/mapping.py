"""The direct visual-motor mapping q_d = f(r_o) of Namiki and Ishikawa (§2, eqs. 1-10).

``f(r_o) = q_c + b(q_c)`` with ``q_c = l_c^{-1}(r_o)`` (DESIGN §1): ``l_c`` is the catch point
with the elbow joint ``i`` linearized about the catching angle ``q_alpha``, and ``b`` a
polynomial that vanishes with its gradient on ``q_i = q_alpha``. On that surface the mapping
equals inverse kinematics, so hand and ball meet in position and velocity, whatever the
polynomial's coefficients ``alpha`` are.

This module is the reference implementation (NumPy and Pinocchio); ``catchmap.mapping.fast`` is
the same mapping as generated C for the control cycle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from catchmap import linalg
from catchmap.arm.newton import newton
from catchmap.arm.robot import Robot
from catchmap.errors import InvalidParameter, MappingError
from catchmap.mapping.linearized import LinearizedKinematics, NearSideInverse
from catchmap.mapping.spec import MappingSpec, basis


@dataclass(frozen=True)
class StartTerms:
    """The mapping at a ball first seen, as the start correction reads it (the fields of
    :class:`MappingState` of the same names)."""

    q_c: np.ndarray
    qd_c: np.ndarray
    phi: np.ndarray
    phi_d: np.ndarray
    q_map: np.ndarray


@dataclass(frozen=True)
class MappingState:
    """The mapping evaluated at one ball state.

    Attributes:
        q, qd, qdd: desired joint angles [rad], velocities [rad/s], accelerations [rad/s²].
        tau: desired torque of eq. 12 [N m]. All of shape (m,).
        q_c, qd_c, qdd_c: q_c = l_c^{-1}(r_o) and its time derivatives, shape (m,).
        phi, phi_d: the monomials and their time derivative at q_c, shape (K,).
        residual: |l_c(q_c) − r_o| [m] of the solve.
        q_map: q_c over the mapped joints (the next cycle's warm start), shape (3,).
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
    q_map: np.ndarray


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
        self.near_side = NearSideInverse(self.kin)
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

        Without a warm start, the near side's closed form
        (:class:`catchmap.mapping.linearized.NearSideInverse`) where the arm's geometry has
        one; else continuation from the catching surface out to r_o along a straight line,
        on the branch where s rises monotonically to 0.

        Returns:
            q_c over the mapped joints [rad], shape (3,), and the residual [m].

        Raises:
            MappingError: r_o is not finite, or Newton did not converge.
        """
        r = np.asarray(r_world, dtype=float)
        if r.shape != (3,) or not np.all(np.isfinite(r)):
            raise MappingError(f"ball position must be 3 finite numbers, got {r!r}")
        if q_warm is None and self.near_side.available:
            q = self.near_side(r)
            if q is None:
                raise MappingError(
                    f"r_o = {np.round(r, 4)} is nearer the shoulder than the catch point comes"
                )
        elif q_warm is None:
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
        return newton(lambda x: self.kin.position(x) - r, self.kin.jacobian, q, tol, max_iter)

    def motion(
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
        qd_map = linalg.solve(J, rd)
        qdd_map = linalg.solve(J, rdd - self.kin.jdot_qdot(q_map, qd_map))
        phi, d1, d2 = basis(self.spec, q_map)
        phi_d = d1 @ qd_map
        phi_dd = d1 @ qdd_map + np.einsum("kab,a,b->k", d2, qd_map, qd_map)
        q_c, qd_c = self.full(q_map), self.full(qd_map, nominal=False)
        qdd_c = self.full(qdd_map, nominal=False)
        q = q_c + alpha.T @ phi
        qd = qd_c + alpha.T @ phi_d
        qdd = qdd_c + alpha.T @ phi_dd
        tau = self.robot.inverse_dynamics(q, qd, qdd)
        return MappingState(
            q, qd, qdd, tau, q_c, qd_c, qdd_c, phi, phi_d, phi_dd, residual, q_map.copy()
        )

    def start_terms(self, r: np.ndarray, rd: np.ndarray, rdd: np.ndarray) -> StartTerms:
        """What the start correction needs of :meth:`motion` at a ball first seen (no warm
        start): the same numbers, without the accelerations and torques it does not use.

        Raises:
            MappingError: as :meth:`motion` does.
        """
        q_map, _ = self.solve(r, None)
        for name, value in (("velocity", rd), ("acceleration", rdd)):
            if not np.all(np.isfinite(value)):
                raise MappingError(f"ball {name} must be finite, got {value!r}")
        qd_map = linalg.solve(self.kin.jacobian(q_map), rd)
        phi, d1, _ = basis(self.spec, q_map, second=False)
        q_c, qd_c = self.full(q_map), self.full(qd_map, nominal=False)
        return StartTerms(q_c, qd_c, phi, d1 @ qd_map, q_map.copy())

    def zero_alpha(self) -> np.ndarray:
        """α = 0: the mapping without free term, shape (K, m)."""
        return np.zeros((self.spec.n_basis, self.spec.m))
