"""The mapping of eqs. 4-10: derivatives, the catch property, start continuity, the branch."""

import numpy as np
import pytest

from catchmap.arm.robot import PEDESTAL_HEIGHT_M, Robot
from catchmap.ball.flight import flight_states
from catchmap.ball.scenarios import generate_throws
from catchmap.errors import MappingError, UnreachableThrow
from catchmap.mapping.mapping import Mapping
from catchmap.mapping.spec import MappingSpec, basis
from catchmap.mapping.start import start_correction
from catchmap.mapping.trace import catch_feasibility, trace_throw

G = np.array([0.0, 0.0, -9.81])
P0 = np.array([3.0, -0.1, 1.6])
V0 = np.array([-8.8, 0.2, 1.0])


def ballistic(t):
    """An exact (drag-free) ball state at time t: r, ṙ, r̈."""
    return P0 + V0 * t + 0.5 * G * t**2, V0 + G * t, G.copy()


@pytest.fixture(scope="module")
def mapping():
    return Mapping(Robot(), MappingSpec(center=(0.0, 0.9, 0.0), scale=(0.4, 0.6, 6.5)))


def rel_err(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1.0)


def test_lc_jacobian_and_jdot_match_finite_differences(mapping):
    kin, rng, eps = mapping.kin, np.random.default_rng(0), 1e-6
    for _ in range(20):
        q, qd = rng.uniform([-0.6, 0.0, -5.0], [0.6, 1.5, 2.0]), rng.uniform(-20, 20, 3)
        J_fd = np.column_stack(
            [(kin.position(q + eps * e) - kin.position(q - eps * e)) / (2 * eps) for e in np.eye(3)]
        )
        assert rel_err(kin.jacobian(q), J_fd) <= 1e-6
        Jdot_fd = (kin.jacobian(q + eps * qd) - kin.jacobian(q - eps * qd)) / (2 * eps)
        assert rel_err(kin.jdot_qdot(q, qd), Jdot_fd @ qd) <= 1e-6


def test_lc_is_l_on_the_catching_surface_and_linear_in_s(mapping):
    robot, rng = mapping.robot, np.random.default_rng(1)
    for _ in range(10):
        q = rng.uniform([-0.6, 0.0, 0.0], [0.6, 1.5, 0.0])
        q[2] = mapping.spec.q_alpha
        np.testing.assert_allclose(
            mapping.kin.position(q), robot.catch_position(mapping.full(q)), atol=1e-14
        )
        tangent = robot.catch_jacobian(mapping.full(q))[:, 3]
        shifted = q + [0.0, 0.0, -4.0]
        np.testing.assert_allclose(
            mapping.kin.position(shifted),
            robot.catch_position(mapping.full(q)) - 4.0 * tangent,
            atol=1e-12,
        )


def test_basis_derivatives_match_finite_differences(mapping):
    spec, rng, eps = mapping.spec, np.random.default_rng(2), 1e-6
    for _ in range(10):
        q = rng.uniform([-0.6, 0.0, -5.0], [0.6, 1.5, 1.5])
        phi, d1, d2 = basis(spec, q)
        d1_fd = np.column_stack(
            [
                (basis(spec, q + eps * e)[0] - basis(spec, q - eps * e)[0]) / (2 * eps)
                for e in np.eye(3)
            ]
        )
        d2_fd = np.stack(
            [
                (basis(spec, q + eps * e)[1] - basis(spec, q - eps * e)[1]) / (2 * eps)
                for e in np.eye(3)
            ],
            axis=-1,
        )
        assert rel_err(d1, d1_fd) <= 1e-6
        assert rel_err(d2, d2_fd) <= 1e-6
    # b and its gradient vanish on the catching surface.
    on = np.array([0.2, 0.7, spec.q_alpha])
    phi, d1, _ = basis(spec, on)
    assert np.all(phi == 0.0) and np.all(d1 == 0.0)
    assert spec.n_basis == 10  # N = 4, three variables: monomials of degree <= 2


def test_desired_rates_match_finite_differences_along_a_throw(mapping):
    alpha = np.random.default_rng(3).normal(0.0, 0.5, (mapping.spec.n_basis, 4))
    h = 1e-5
    q_warm = None
    for t in np.linspace(0.0, 0.25, 6):
        state = mapping.motion(alpha, *ballistic(t), q_warm)
        q_warm = state.q_c[[0, 1, 3]]
        plus = mapping.motion(alpha, *ballistic(t + h), q_warm)
        minus = mapping.motion(alpha, *ballistic(t - h), q_warm)
        assert rel_err(state.qd, (plus.q - minus.q) / (2 * h)) <= 1e-6
        assert rel_err(state.qdd, (plus.qd - minus.qd) / (2 * h)) <= 1e-6
        assert rel_err(state.qd_c, (plus.q_c - minus.q_c) / (2 * h)) <= 1e-6
        # B = ∂b/∂q and Ḃ through the rates: q̇_d − q̇_c = B q̇_c, q̈_d − q̈_c = B q̈_c + Ḃ q̇_c.
        _, d1, _ = basis(mapping.spec, q_warm)
        B = alpha.T @ d1
        np.testing.assert_allclose(state.qd - state.qd_c, B @ state.qd_c[[0, 1, 3]], atol=1e-9)


def _crossing_time(mapping):
    """Bisection on s(t) = q_c,i(t) − q_alpha for the ballistic throw."""
    lo, hi = 0.0, 0.5
    q_lo, _ = mapping.solve(ballistic(lo)[0])
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        q_mid, _ = mapping.solve(ballistic(mid)[0], q_lo)
        if mapping.s(q_mid) < 0:
            lo, q_lo = mid, q_mid
        else:
            hi = mid
    return 0.5 * (lo + hi), q_lo


def test_catch_property_for_random_alpha(mapping):
    """Where q_c,i crosses q_alpha, hand and ball coincide in position and velocity."""
    robot = mapping.robot
    t_cross, q_near = _crossing_time(mapping)
    r, rd, rdd = ballistic(t_cross)
    rng = np.random.default_rng(4)
    for _ in range(10):
        alpha = rng.normal(0.0, 2.0, (mapping.spec.n_basis, 4))
        state = mapping.motion(alpha, r, rd, rdd, q_near)
        assert abs(state.q_c[3] - mapping.spec.q_alpha) < 1e-9
        assert np.linalg.norm(robot.catch_position(state.q) - r) <= 1e-9
        hand_velocity = robot.catch_jacobian(state.q) @ state.qd
        assert np.linalg.norm(hand_velocity - rd) <= 1e-7


def test_start_continuity_holds_after_the_correction(mapping):
    rng = np.random.default_rng(5)
    r, rd, rdd = ballistic(0.0)
    state0 = mapping.motion(mapping.zero_alpha(), r, rd, rdd)
    for _ in range(10):
        q_start, qd_start = rng.uniform(-1, 1, 4) + [0, 0.5, 0, 2.0], rng.uniform(-2, 2, 4)
        alpha_star = rng.normal(0.0, 1.0, (mapping.spec.n_basis, 4))
        alpha = start_correction(
            alpha_star, state0.phi, state0.phi_d, q_start - state0.q_c, qd_start - state0.qd_c
        )
        state = mapping.motion(alpha, r, rd, rdd, state0.q_c[[0, 1, 3]])
        assert np.max(np.abs(state.q - q_start)) <= 1e-9
        assert np.max(np.abs(state.qd - qd_start)) <= 1e-9


def test_correction_is_the_minimum_norm_change(mapping):
    r, rd, rdd = ballistic(0.0)
    s0 = mapping.motion(mapping.zero_alpha(), r, rd, rdd)
    rng = np.random.default_rng(6)
    alpha_star = rng.normal(size=(mapping.spec.n_basis, 4))
    err_q, err_qd = rng.normal(size=4), rng.normal(size=4)
    alpha = start_correction(alpha_star, s0.phi, s0.phi_d, err_q, err_qd)
    # Any other solution differs by a null-space move of C, which only adds norm.
    C = np.vstack([s0.phi, s0.phi_d])
    null = np.linalg.svd(C)[2][2:].T
    other = alpha + null @ rng.normal(size=(null.shape[1], 4))
    np.testing.assert_allclose(C @ other, C @ alpha, atol=1e-9)
    assert np.linalg.norm(alpha - alpha_star) < np.linalg.norm(other - alpha_star)


@pytest.fixture(scope="module")
def traces(mapping):
    throws = generate_throws(20, seed=21, robot=mapping.robot)
    return throws, [trace_throw(mapping, flight_states(t), t.name) for t in throws]


def test_branch_is_right_on_every_generated_throw(mapping, traces):
    robot = mapping.robot
    shoulder = np.array([0.0, 0.0, PEDESTAL_HEIGHT_M + 0.346])
    q_surface = np.array([0.0, 0.0, 0.0, mapping.spec.q_alpha])
    radius = np.linalg.norm(robot.catch_position(q_surface) - shoulder)
    for throw, trace in zip(*traces, strict=True):
        s = trace.q_map[:, 2] - mapping.spec.q_alpha
        assert trace.monotonic and np.all(np.diff(s) > 0)
        assert -8.0 < s[0] < -5.0, "s rises from about -7 rad for a ball ~3 m out"
        # J1 points at the ball (the front branch), whatever the shoulder does.
        r = throw.p_world[0]
        assert trace.q_map[0, 0] == pytest.approx(np.arctan2(r[1], r[0]), abs=1e-9)
        # s = 0 where the ball crosses the catching surface: for the WAM with J3 = 0 a
        # sphere about the shoulder, through the catch pose.
        assert np.linalg.norm(trace.r_catch - shoulder) == pytest.approx(radius, abs=1e-4)


def test_solve_errors_are_explicit(mapping):
    with pytest.raises(MappingError, match="finite"):
        mapping.solve(np.array([np.nan, 0.0, 1.0]))
    with pytest.raises(MappingError, match="did not converge"):
        # Newton from a far-off warm start on the shoulder axis does not converge.
        mapping.solve(np.array([0.0, 0.0, 0.846]), np.array([0.0, 0.0, 1.57]), max_iter=3)


def test_a_throw_that_never_arrives_is_unreachable(mapping):
    from catchmap.ball.throw import Throw

    t = np.arange(0, 0.3, 1e-3)
    away = Throw(t, P0 + np.outer(t, [5.0, 0.0, 0.0]), name="away", v_release=[5.0, 0, 0])
    with pytest.raises(UnreachableThrow, match="never reaches the catching surface"):
        trace_throw(mapping, flight_states(away), "away")


def test_feasibility_is_independent_of_alpha_and_separates_the_profiles():
    throw = generate_throws(1, seed=0)[0]
    states = flight_states(throw)
    fast_arm = catch_feasibility(Mapping(Robot("highspeed")), states)
    stock_arm = catch_feasibility(Mapping(Robot("stock")), states)
    np.testing.assert_allclose(fast_arm.qd_catch, stock_arm.qd_catch, rtol=1e-9)
    assert fast_arm.feasible and not stock_arm.feasible
    assert stock_arm.ratio[3] > 4.0, "the stock elbow is several times too slow"
    assert "NOT feasible" in stock_arm.line()


def test_the_start_terms_are_the_motions_at_zero_alpha_bit_for_bit(mapping):
    for family in ("paper", "late", "lob", "wide"):
        states = flight_states(generate_throws(1, seed=31, scenario=family)[0])
        for k in range(0, len(states.t_s), 41):
            p, v, a = states.p[k], states.v[k], states.a[k]
            try:
                full = mapping.motion(mapping.zero_alpha(), p, v, a)
            except MappingError:
                with pytest.raises(MappingError):
                    mapping.start_terms(p, v, a)
                continue
            start = mapping.start_terms(p, v, a)
            for name in ("q_c", "qd_c", "phi", "phi_d", "q_map"):
                np.testing.assert_array_equal(getattr(start, name), getattr(full, name))
    with pytest.raises(MappingError, match="acceleration"):
        mapping.start_terms(states.p[0], states.v[0], np.full(3, np.nan))
    _, d1, d2 = basis(mapping.spec, mapping.spec.offset, second=False)
    assert d2 is None and np.array_equal(d1, basis(mapping.spec, mapping.spec.offset)[1])
