"""Newton's method on a square system, the one solver behind l_c⁻¹ and the catch point's
inverse kinematics."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from catchmap import linalg


def newton(
    residual: Callable[[np.ndarray], np.ndarray],
    jacobian: Callable[[np.ndarray], np.ndarray],
    x: np.ndarray,
    tol: float,
    max_iter: int,
) -> tuple[np.ndarray, float]:
    """Newton steps ``x ← x − J(x)⁻¹ r(x)`` until ``|r(x)| <= tol`` or ``max_iter`` steps.

    Args:
        residual: r(x), shape (n,). jacobian: ∂r/∂x, shape (n, n).
        x: the start, shape (n,). tol: residual norm to stop at (0: always ``max_iter``
            steps, unless r is exactly 0).

    Returns:
        the last x and the norm of the last residual evaluated (before the last step when
        the iteration cap is reached).
    """
    norm = np.inf
    for _ in range(max_iter):
        err = residual(x)
        norm = linalg.norm(err)
        if norm <= tol:
            break
        x = x - linalg.solve(jacobian(x), err)
    return x, norm
