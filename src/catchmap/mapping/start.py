"""Start continuity (eqs. 7, 10): the correction of α that makes the mapping start where the
arm is."""

from __future__ import annotations

import numpy as np

from catchmap.errors import MappingError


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
