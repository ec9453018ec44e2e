"""The structure of a mapping (DESIGN §1): which joints are mapped, the catching angle, and
the free term's monomial basis φ of eq. 9 with its derivatives."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from catchmap.errors import InvalidParameter

MAX_DEGREE = 12
"""Highest polynomial order N: K = 286 monomials at N = 12. K, and learning's memory with
it, grows as N³ (`catchmap learn --degree 99` asked for 195 GiB)."""


@dataclass(frozen=True)
class MappingSpec:
    """The structure of a mapping (everything but the learned coefficients).

    Attributes:
        elbow: index (0-based) of the elbow-like joint i; default joint 4.
        q_alpha: catching angle of the elbow in [rad].
        mapped: indices of the three distinct joints solved for in q_c (``elbow`` among
            them, and the others before it in the chain); the rest stay at ``q_nominal``.
            Their motion must move the catch point in three directions (l_c's Jacobian
            invertible), which depends on the arm: `LearnedMapping.check_robot` checks it.
        q_nominal: values of the joints that are not mapped in [rad], shape (m,).
        degree: N, the polynomial's order, in [2, `MAX_DEGREE`]; monomials have total
            exponent <= N - 2 before the factor (q_i - q_alpha)^2.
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
        if not 2 <= self.degree <= MAX_DEGREE:
            raise InvalidParameter(
                f"polynomial degree N must be in [2, {MAX_DEGREE}], got {self.degree}"
            )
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

    @property
    def offset(self) -> np.ndarray:
        """Where the polynomial's variables are 0: ``center``, with q_alpha for the elbow
        [rad], shape (3,)."""
        offset = np.array(self.center, dtype=float)
        offset[self.elbow_slot] = self.q_alpha
        return offset

    @property
    def powers(self) -> np.ndarray:
        """Each monomial's exponents of the scaled variables, the elbow's factor
        (q_i − q_alpha)² included, shape (K, 3)."""
        powers = np.array(self.exponents, dtype=int)
        powers[:, self.elbow_slot] += 2
        return powers


def basis(spec: MappingSpec, q_mapped: np.ndarray, second: bool = True):
    """Monomials φ(q) of eq. 9 with their first and second derivatives.

    Args:
        q_mapped: the mapped joints' angles in [rad], shape (..., 3).
        second: whether to form the second derivatives (False: None in their place; φ and
            ∂φ/∂q are the same numbers either way).

    Returns:
        φ of shape (..., K), ∂φ/∂q of shape (..., K, 3) and ∂²φ/∂q² of shape (..., K, 3, 3),
        with q the mapped joints (not the scaled variables).
    """
    scale = np.asarray(spec.scale, dtype=float)
    x = ((np.asarray(q_mapped, dtype=float) - spec.offset) / scale)[..., None, :]  # (..., 1, 3)
    powers = spec.powers.astype(float)

    def pw(p):
        """x**p, and 0 where p < 0 (the derivative of a constant)."""
        return np.where(p >= 0, x ** np.maximum(p, 0), 0.0)

    t0, t1, t2 = pw(powers), powers * pw(powers - 1), powers * (powers - 1) * pw(powers - 2)
    n = powers.shape[1]
    phi = np.prod(t0, axis=-1)
    d1 = np.empty((*phi.shape, n))
    d2 = np.empty((*phi.shape, n, n)) if second else None
    for a in range(n):
        for b in range(n) if second else (a,):
            factors = [t0[..., c] for c in range(n) if c not in (a, b)]
            rest = np.prod(factors, axis=0) if factors else np.ones_like(phi)
            if a == b:
                if second:
                    d2[..., a, a] = t2[..., a] * rest / scale[a] ** 2
                d1[..., a] = t1[..., a] * rest / scale[a]
            else:
                d2[..., a, b] = t1[..., a] * t1[..., b] * rest / (scale[a] * scale[b])
    return phi, d1, d2
