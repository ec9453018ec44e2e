"""Small dense linear algebra on the 1 kHz path: ``np.linalg.solve`` and ``np.linalg.cond``
for one float matrix, the very LAPACK calls NumPy makes, without its per-call checks.

``np.linalg.solve`` spends ~5.5 µs on a 3x3 system, most of it on inspecting its arguments
(stacks, dtypes, wrappers) and on its error state; the gufunc it ends in takes ~1.4 µs
(~3.9 µs with that error state, as :func:`solve` calls it). :func:`solve`
calls the same gufunc with the same signature and floating-point error handling, so the
result is the same array bit for bit and a singular matrix raises the same
``LinAlgError``; anything but a float64 square matrix and vector goes to NumPy itself.
:func:`cond` is ``np.linalg.cond(x)`` (the 2-norm) the same way, :func:`norm` a vector's
``np.linalg.norm`` (the square root of its dot product, as NumPy computes it).
"""

from __future__ import annotations

import math

import numpy as np

try:  # NumPy's own gufuncs (private, stable since NumPy 1.8); absent: NumPy's functions
    from numpy.linalg import _umath_linalg
except ImportError:  # pragma: no cover - a NumPy without them
    _umath_linalg = None

_FLOAT = np.dtype(float)


def _raise_singular(err, flag):
    raise np.linalg.LinAlgError("Singular matrix")


def _raise_svd(err, flag):
    raise np.linalg.LinAlgError("SVD did not converge")


def _square(a) -> bool:
    return type(a) is np.ndarray and a.dtype == _FLOAT and a.ndim == 2 and a.shape[0] == a.shape[1]


def solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(a, b)``: x with a x = b, a of shape (n, n), b of shape (n,) or
    (n, k)."""
    if (
        _umath_linalg is not None
        and _square(a)
        and type(b) is np.ndarray
        and b.dtype == _FLOAT
        and 1 <= b.ndim <= 2
        and b.shape[0] == a.shape[0] > 0
    ):
        gufunc = _umath_linalg.solve1 if b.ndim == 1 else _umath_linalg.solve
        # np.linalg.solve's own error state: LAPACK's singular flag raises.
        with np.errstate(
            call=_raise_singular, invalid="call", over="ignore", divide="ignore", under="ignore"
        ):
            return gufunc(a, b, signature="dd->d")
    return np.linalg.solve(a, b)


def cond(x: np.ndarray) -> float:
    """``np.linalg.cond(x)``: the ratio of x's largest to smallest singular value (inf for a
    singular x, NaN only where x holds NaN), x of shape (n, n)."""
    if _umath_linalg is None or not _square(x) or x.shape[0] == 0:
        return float(np.linalg.cond(x))
    with np.errstate(
        call=_raise_svd, invalid="call", over="ignore", divide="ignore", under="ignore"
    ):
        s = _umath_linalg.svd(x, signature="d->d")
    with np.errstate(all="ignore"):
        r = s[0] / s[-1]
    if np.isnan(r) and not np.isnan(x).any():
        return float("inf")
    return float(r)


def norm(x: np.ndarray) -> float:
    """``float(np.linalg.norm(x))`` for a vector, shape (n,)."""
    if type(x) is np.ndarray and x.dtype == _FLOAT and x.ndim == 1 and x.flags.c_contiguous:
        return math.sqrt(x.dot(x))  # NumPy's: sqrt(x.dot(x)) on x (a copy, if strided)
    return float(np.linalg.norm(x))
