"""The core's ball filter (core/src/estimator.cpp, through catchmap.perception.estimator)
against the mathematics: the Kalman equations written out on a drag-free ball, where one
RK4 step and the linearization are exact; the gate at its bound; the new path's least
squares; the Magnus term of a spinning model; and what it refuses."""

import math

import numpy as np
import pytest

from catchmap import _core
from catchmap.ball.flight import ball_model
from catchmap.ball.params import BallParams
from catchmap.errors import InvalidParameter
from catchmap.perception.estimator import BallEstimator, EstimatorConfig

CALM = BallParams(drag_coefficient=0.0)  # gravity only
G = CALM.gravity
R1 = np.array([[4e-6, 1e-6, 0.0], [1e-6, 9e-6, 2e-6], [0.0, 2e-6, 5e-6]])


def _predicted(x, P, dt, q):
    """The prediction of a drag-free ball, written out: constant acceleration (exact)."""
    F = np.eye(6)
    F[:3, 3:] = dt * np.eye(3)
    Gm = np.vstack([0.5 * dt**2 * np.eye(3), dt * np.eye(3)])
    x = F @ x + np.concatenate([[0, 0, -0.5 * G * dt**2], [0, 0, -G * dt]])
    return x, F @ P @ F.T + q * Gm @ Gm.T


def _fused(x, P, z, R):
    H = np.eye(3, 6)
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    return x + K @ (z - H @ x), (np.eye(6) - K @ H) @ P


def test_a_predict_and_update_are_the_kalman_equations():
    config = EstimatorConfig()
    estimator = BallEstimator(config, CALM)
    p0, z = np.array([3.0, 0.2, 1.0]), np.array([2.994, 0.2001, 1.003])
    assert estimator.update(0.0, p0, R1)
    x = np.concatenate([p0, np.zeros(3)])
    P = np.zeros((6, 6))
    P[:3, :3], P[3:, 3:] = R1, config.init_speed_sigma**2 * np.eye(3)
    np.testing.assert_array_equal(estimator.x, x)
    np.testing.assert_array_equal(estimator.P, P)
    for k, dt in enumerate((1e-3, 2e-3, 1e-3), start=1):
        t = estimator.t_s + dt
        assert estimator.update(t, z + 0.001 * k, R1)
        x, P = _fused(*_predicted(x, P, dt, config.accel_sigma**2), z + 0.001 * k, R1)
        np.testing.assert_allclose(estimator.x, x, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(estimator.P, P, rtol=1e-9, atol=1e-15)
        np.testing.assert_array_equal(estimator.P, estimator.P.T)


def _track(estimator, n=12, dt=1e-3, v=(-6.0, 0.1, 3.0)):
    """n noise-free samples of a drag-free flight from (3, 0, 1) at v; the last time."""
    v = np.asarray(v)
    for k in range(n):
        t = k * dt
        estimator.update(t, np.array([3.0, 0.0, 1.0]) + v * t + [0, 0, -0.5 * G * t * t], R1)
    return (n - 1) * dt


@pytest.mark.parametrize("side", [1 - 1e-6, 1 + 1e-6])
def test_the_gate_refuses_beyond_its_bound_and_not_before(side):
    config = EstimatorConfig()
    estimator = BallEstimator(config, CALM)
    t = _track(estimator) + 1e-3
    x, P = _predicted(estimator.x, estimator.P, 1e-3, config.accel_sigma**2)
    S = P[:3, :3] + R1
    w, V = np.linalg.eigh(S)
    y = V[:, 0] * math.sqrt(side * config.gate * w[0])  # y S^-1 y = side * gate
    rejected = estimator.rejected
    taken = estimator.update(t, x[:3] + y, R1)
    assert taken == (side < 1) and estimator.rejected == rejected + (side > 1)


def test_a_new_path_is_the_least_squares_flight_of_the_gated_run():
    config = EstimatorConfig()
    estimator = BallEstimator(config, CALM)
    t0 = _track(estimator, n=40)
    p1, v1 = estimator.x[:3] + [0.05, 0.0, 0.0], np.array([4.0, 1.0, 2.0])  # a deflection
    times = t0 + 1e-3 * np.arange(1, 10)
    for t in times:
        s = t - t0
        assert estimator.manoeuvres == 0
        estimator.update(t, p1 + v1 * s + [0, 0, -0.5 * G * s * s], R1)
    assert estimator.manoeuvres == 1 and estimator.confirmed and estimator.t_s == times[-1]
    s = times[-1] - t0
    np.testing.assert_allclose(estimator.x[:3], p1 + v1 * s + [0, 0, -0.5 * G * s * s], atol=1e-9)
    np.testing.assert_allclose(estimator.x[3:], v1 + [0, 0, -G * s], atol=1e-6)
    # Its covariance: (A^T A)^-1 of the fit's design [1, t] (all nine gated samples: the
    # ninth makes the run 8 ms long) times the run's covariance.
    A = np.column_stack([np.ones(len(times)), times - times[-1]])
    np.testing.assert_allclose(estimator.P, np.kron(np.linalg.inv(A.T @ A), R1), rtol=1e-9)


def test_a_spinning_model_predicts_with_its_magnus_term():
    """The filter's model is the ball's own: a spinning ball's flight by the core's
    integrator, fed noise-free, is predicted 100 ms ahead to under a micrometre (a model
    without the lift is millimetres off)."""
    spin = BallParams(lift_coefficient=0.2, spin=(0.0, 0.0, 150.0))
    flat = BallParams(lift_coefficient=0.0)
    model = ball_model(spin)
    x = np.concatenate([[3.0, 0.2, 1.0], [-7.0, 0.0, 3.0], model[:3], model[3:]])
    x = np.concatenate([x, np.zeros(3), np.eye(3).ravel()])
    out = np.empty((301, 9))
    _core.fly(x, 300, 1e-3, -1, np.zeros(301, dtype=np.uint8), out)
    errors = {}
    for name, ball in (("spin", spin), ("flat", flat)):
        estimator = BallEstimator(EstimatorConfig(meas_sigma_m=1e-4, accel_sigma=0.01), ball)
        for k in range(150):
            estimator.update(k * 1e-3, out[k, :3])
        errors[name] = np.linalg.norm(estimator.state_at(0.249).p - out[249, :3])
    assert errors["spin"] < 1e-6 and errors["flat"] > 1e-3


def test_what_it_refuses():
    estimator = BallEstimator(EstimatorConfig(), CALM)
    t = _track(estimator)
    before = (estimator.x, estimator.P, estimator.accepted, estimator.rejected)
    assert not estimator.update(t, estimator.x[:3])  # not after the state's time
    assert not estimator.update(float("nan"), estimator.x[:3])
    assert estimator.rejected == before[3] + 2
    for bad in ([51.0, 0.0, 1.0], [np.nan, 0.0, 1.0], [1.0, 2.0], "abc", [[1, 2, 3]]):
        assert not estimator.update(t + 1e-3, bad)  # no measurement: predicted only
        t += 1e-3
    assert estimator.accepted == before[2]
    # A covariance that is not one is the isotropic bound, as if none were given.
    twins = [BallEstimator(EstimatorConfig(), CALM) for _ in range(2)]
    asymmetric = np.array([[1e-6, 1e-3, 0], [0, 1e-6, 0], [0, 0, 1e-6]])
    for cov, twin in zip((asymmetric, None), twins, strict=True):
        _track(twin)
        twin.update(0.02, np.array([2.9, 0.0, 1.05]), cov)
    np.testing.assert_array_equal(twins[0].P, twins[1].P)
    with pytest.raises(InvalidParameter, match="positive"):
        EstimatorConfig(gate=float("nan"))


def test_a_copy_keeps_the_track_and_a_pickle_only_a_fresh_filter():
    import copy
    import pickle

    estimator = BallEstimator(EstimatorConfig(), CALM)
    fresh = pickle.loads(pickle.dumps(estimator))
    assert fresh.config == estimator.config and fresh.x is None
    t = _track(estimator)
    twin = copy.deepcopy(estimator)
    for filt in (estimator, twin):
        filt.update(t + 1e-3, np.array([2.99, 0.0, 1.03]))
    np.testing.assert_array_equal(twin.P, estimator.P)
    assert (twin.accepted, twin.t_s) == (estimator.accepted, estimator.t_s)
    with pytest.raises(TypeError, match="reset"):
        pickle.dumps(estimator)
    with pytest.raises(ValueError, match="finite"):
        _core.BallEstimator((1.0,) * 8, (float("nan"), -9.81, 0.0, 0.0, 0.0, 0.0))
