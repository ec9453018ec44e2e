"""catchmap.linalg gives what NumPy gives, bit for bit, errors included."""

import numpy as np
import pytest

from catchmap import linalg


def _outcome(function, *args):
    try:
        return function(*args)
    except np.linalg.LinAlgError as exc:
        return repr(exc)


def _same(x, y) -> bool:
    if isinstance(x, str) or isinstance(y, str):
        return x == y
    return np.array_equal(x, y, equal_nan=True) and np.shape(x) == np.shape(y)


SPECIAL = [
    np.zeros((3, 3)),
    np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [1.0, 0.0, 0.0]]),
    np.full((3, 3), np.nan),
    np.full((3, 3), np.inf),
    np.diag([1.0, 1e-300, 1.0]),
    np.eye(3)[[1, 0, 2]],
]


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_solve_and_cond_are_numpys_bit_for_bit(n):
    rng = np.random.default_rng(n)
    for _ in range(500):
        a = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-4, 4)
        b = rng.normal(size=n)
        assert _same(linalg.solve(a, b), np.linalg.solve(a, b))
        B = rng.normal(size=(n, 4))
        assert _same(linalg.solve(a, B), np.linalg.solve(a, B))
        assert linalg.cond(a) == np.linalg.cond(a)
        assert linalg.norm(b) == np.linalg.norm(b)


@pytest.mark.parametrize("a", SPECIAL)
def test_singular_and_non_finite_as_numpy(a):
    for b in (np.ones(3), np.ones((3, 2))):
        assert _same(_outcome(linalg.solve, a, b), _outcome(np.linalg.solve, a, b))
    assert _same(_outcome(linalg.cond, a), _outcome(np.linalg.cond, a))


def test_other_arguments_go_to_numpy():
    a = np.eye(3)
    assert _same(linalg.solve(a.tolist(), [1, 2, 3]), np.linalg.solve(a, [1, 2, 3]))
    assert _same(linalg.solve(a, np.ones((2, 3, 2))), np.linalg.solve(a, np.ones((2, 3, 2))))
    with pytest.raises(np.linalg.LinAlgError):
        linalg.solve(np.ones((2, 3)), np.ones(2))
    assert linalg.cond(np.eye(2, dtype=np.float32)) == np.linalg.cond(np.eye(2, dtype=np.float32))


def test_norm_as_numpy():
    with np.errstate(over="ignore"):
        for x in (np.array([np.nan, 1.0]), np.array([np.inf, 1.0]), np.zeros(0), np.full(3, 1e200)):
            assert _same(linalg.norm(x), np.linalg.norm(x))
    assert linalg.norm([3, 4]) == 5.0
    assert linalg.norm(np.ones((2, 2))) == np.linalg.norm(np.ones((2, 2)))


def test_norm_of_a_strided_vector_as_numpy():
    # NumPy copies a strided vector before its dot product; the dot of the view rounds
    # otherwise (found in review: 1 in 5 such vectors differed in the last bit).
    rng = np.random.default_rng(9)
    for _ in range(2000):
        x = rng.normal(size=int(rng.integers(2, 40))) * 10.0 ** rng.uniform(-3, 3)
        for view in (x[::2], x[::3], x[::-1], x[1:]):
            assert linalg.norm(view) == float(np.linalg.norm(view))
