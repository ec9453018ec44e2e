"""Ball flight against exact and fine-step references; the throw generator."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from catchmap.ball.flight import acceleration, crossing_of_plane_x, integrate_flight
from catchmap.ball.params import DEFAULT_BALL, BallParams
from catchmap.ball.scenarios import DEFAULT_SCENARIO, aim_velocity, generate_throws
from catchmap.errors import InvalidParameter, UnreachableThrow

P0 = np.array([3.0, 0.1, 1.6])
V0 = np.array([-9.0, -0.3, 1.5])


def test_no_drag_matches_closed_form():
    vacuum = BallParams(drag_coefficient=0.0)
    t, p, v = integrate_flight(P0, V0, 0.5, ball=vacuum)
    exact = P0 + V0 * t[:, None] - 0.5 * np.array([0, 0, 9.81]) * t[:, None] ** 2
    assert np.max(np.abs(p - exact)) <= 1e-6
    np.testing.assert_allclose(v[:, 2], V0[2] - 9.81 * t, atol=1e-9)


def test_drag_matches_fine_step_reference():
    t, p, _ = integrate_flight(P0, V0, 0.5)
    reference = solve_ivp(
        lambda _, y: np.concatenate([y[3:], acceleration(y[3:])]),
        (0.0, 0.5),
        np.concatenate([P0, V0]),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        t_eval=t,
    )
    assert np.max(np.abs(p - reference.y[:3].T)) <= 1e-3
    # And in fact far better than the mm required.
    assert np.max(np.abs(p - reference.y[:3].T)) <= 1e-8


def test_drag_is_about_2_m_per_s2_at_9_m_per_s():
    a = acceleration(np.array([9.0, 0.0, 0.0]))
    assert a[0] == pytest.approx(-2.04, abs=0.01)
    assert a[2] == pytest.approx(-9.81)


def test_magnus_term_lifts_a_backspinning_ball():
    # Flying toward -x, backspin (the ball's top turning back toward the thrower) is about
    # +y, and omega x v points up.
    spinning = BallParams(lift_coefficient=1.0, spin=(0.0, 100.0, 0.0))
    a_spin = acceleration(np.array([-9.0, 0.0, 0.0]), spinning)
    a_plain = acceleration(np.array([-9.0, 0.0, 0.0]))
    assert a_spin[2] > a_plain[2]
    np.testing.assert_allclose(a_spin[:2], a_plain[:2])


def test_integration_is_batched():
    p0 = np.stack([P0, P0 + 0.1])
    v0 = np.stack([V0, V0 * 0.9])
    _, p, _ = integrate_flight(p0, v0, 0.3)
    _, p1, _ = integrate_flight(p0[1], v0[1], 0.3)
    np.testing.assert_allclose(p[:, 1], p1, atol=1e-14)


@pytest.fixture(scope="module")
def throws():
    return generate_throws(40, seed=11)


def test_generated_throws_pass_through_their_aim(throws):
    p0 = np.array([t.p_world[0] for t in throws])
    v0 = np.array([t.v_release for t in throws])
    aim = np.array([t.p_aim for t in throws])
    # An independent fine-step flight (DOP853, tight tolerances) to the aim plane.
    for k in range(len(throws)):
        hit = solve_ivp(
            lambda _, y: np.concatenate([y[3:], acceleration(y[3:])]),
            (0.0, 1.0),
            np.concatenate([p0[k], v0[k]]),
            method="DOP853",
            rtol=1e-12,
            atol=1e-12,
            events=lambda _, y, x=aim[k, 0]: y[0] - x,
        )
        point = hit.y_events[0][0][:3]
        assert np.linalg.norm(point - aim[k]) <= 5e-3
        assert np.linalg.norm(point - aim[k]) <= 1e-6


def test_generated_throws_follow_the_scenario(throws):
    sc = DEFAULT_SCENARIO
    for throw in throws:
        p, v = throw.p_world[0], throw.v_release
        assert sc.release_x[0] <= p[0] <= sc.release_x[1]
        assert sc.release_z[0] <= p[2] <= sc.release_z[1]
        assert sc.speed[0] <= np.linalg.norm(v) <= sc.speed[1]
        assert v[0] < 0, "thrown toward the arm"
        np.testing.assert_allclose(np.diff(throw.t_s), 1.0 / sc.rate_hz, atol=1e-12)
        assert throw.p_world[-1][0] < throw.p_aim[0], "sampled until past the aim point"
        assert np.all(np.isfinite(throw.p_world))


def test_same_seed_same_throws(throws):
    again = generate_throws(5, seed=11)
    for a, b in zip(throws[:5], again, strict=True):
        np.testing.assert_array_equal(a.p_world, b.p_world)
        assert a.name == b.name
    other = generate_throws(5, seed=12)
    assert not np.allclose(other[0].p_world[0], throws[0].p_world[0])


@pytest.mark.parametrize("family", ["paper", "wide", "lob"])
def test_a_throw_is_the_same_in_a_larger_set(family):
    """Throw k of a seed depends only on (seed, k): the first throws of a larger set are the
    same throws bit for bit (each throw's aim stops at its own convergence, not at the
    slowest of the batch: wide throws differed in their last bits before)."""
    import dataclasses

    def bits(throw):
        return [
            x.tobytes() if isinstance(x, np.ndarray) else repr(x)
            for x in (getattr(throw, f.name) for f in dataclasses.fields(throw))
        ]

    few, many = (
        generate_throws(10, seed=0, scenario=family),
        generate_throws(100, seed=0, scenario=family),
    )
    assert [bits(t) for t in few] == [bits(t) for t in many[:10]]


def test_throw_arrays_are_read_only(throws):
    with pytest.raises(ValueError):
        throws[0].p_world[0, 0] = 0.0


def test_unreachable_aims_are_refused():
    with pytest.raises(UnreachableThrow, match="too low"):
        aim_velocity(np.array([[3.0, 0.0, 1.5]]), np.array([[0.5, 0.0, 3.5]]), np.array([5.0]))
    with pytest.raises(UnreachableThrow, match="nearer the arm"):
        aim_velocity(np.array([[0.5, 0.0, 1.5]]), np.array([[3.0, 0.0, 1.0]]), np.array([9.0]))


def test_crossing_reports_flights_that_never_cross():
    t, p, v = integrate_flight(np.array([[3.0, 0, 1.5]]), np.array([[1.0, 0, 0]]), 0.2)
    times, points = crossing_of_plane_x(t, p, v, np.array([0.5]))
    assert np.isnan(times[0]) and np.all(np.isnan(points[0]))


def test_bad_parameters_are_refused():
    with pytest.raises(InvalidParameter):
        BallParams(radius=0.0)
    with pytest.raises(InvalidParameter):
        generate_throws(0)
    with pytest.raises(InvalidParameter):
        integrate_flight(P0, V0, 0.1, dt_s=0.0)
    assert DEFAULT_BALL.drag_per_speed2 == pytest.approx(0.02513, rel=1e-3)
