"""The generated-C control cycle against the reference mapping, and the symbolic model."""

import casadi as ca
import numpy as np
import pytest

from catchmap.arm.robot import Robot
from catchmap.arm.symbolic import frame_position, rnea
from catchmap.ball.flight import flight_states
from catchmap.ball.scenarios import generate_throws
from catchmap.mapping.fast import FastMapping, FastTrace
from catchmap.mapping.mapping import Mapping
from catchmap.mapping.spec import MappingSpec
from catchmap.mapping.trace import trace_throw
from catchmap.native import cache_dir


@pytest.fixture(scope="module")
def mapping():
    return Mapping(Robot(), MappingSpec(center=(0.0, 0.9, 0.0), scale=(0.4, 0.6, 6.5)))


def test_symbolic_kinematics_and_dynamics_equal_pinocchio():
    robot = Robot("stock")
    q, qd, qdd = (ca.SX.sym(n, 4) for n in ("q", "qd", "qdd"))
    position = ca.Function("l", [q], [frame_position(robot.model, robot.catch_frame, q)])
    torque = ca.Function("tau", [q, qd, qdd], [rnea(robot.model, q, qd, qdd)])
    rng = np.random.default_rng(0)
    for _ in range(100):
        x, v, a = rng.uniform(-2, 2, 4), rng.uniform(-20, 20, 4), rng.uniform(-100, 100, 4)
        np.testing.assert_allclose(position(x).full().ravel(), robot.catch_position(x), atol=1e-12)
        np.testing.assert_allclose(
            torque(x, v, a).full().ravel(), robot.inverse_dynamics(x, v, a), atol=1e-9
        )


@pytest.mark.parametrize("use_compiler", [True, False])
def test_fast_path_equals_reference_along_a_throw(mapping, use_compiler):
    fast = FastMapping(mapping, use_compiler=use_compiler)
    assert fast.compiled == use_compiler
    throw = generate_throws(1, seed=8)[0]
    states = flight_states(throw)
    alpha = np.random.default_rng(1).normal(0.0, 0.5, (mapping.spec.n_basis, 4))
    first = mapping.motion(alpha, states.p[0], states.v[0], states.a[0])
    fast.start(alpha, first.q_c[[0, 1, 3]])
    q_warm = None
    for k in range(0, 280, 7):
        ref = mapping.motion(alpha, states.p[k], states.v[k], states.a[k], q_warm)
        q_warm = ref.q_c[[0, 1, 3]]
        fast.start(alpha, q_warm)  # the same warm start as the reference's solution
        fast.cycle(states.p[k], states.v[k], states.a[k])
        for got, want in (
            (fast.q, ref.q),
            (fast.qd, ref.qd),
            (fast.qdd, ref.qdd),
            (fast.tau, ref.tau),
        ):
            np.testing.assert_allclose(got, want, atol=1e-9, rtol=1e-9)
        assert fast.residual < 1e-12


def test_fast_path_tracks_a_throw_from_its_own_warm_start(mapping):
    fast = FastMapping(mapping)
    throw = generate_throws(1, seed=9)[0]
    states = flight_states(throw)
    alpha = mapping.zero_alpha()
    first = mapping.motion(alpha, states.p[0], states.v[0], states.a[0])
    fast.start(alpha, first.q_c[[0, 1, 3]])
    for k in range(250):
        fast.cycle(states.p[k], states.v[k], states.a[k])
        assert fast.residual < 1e-10
    ref = mapping.motion(alpha, states.p[249], states.v[249], states.a[249])
    np.testing.assert_allclose(fast.tau, ref.tau, atol=1e-9)


def test_compiled_cycle_is_cached_by_model(mapping, tmp_path, monkeypatch):
    # A cache of its own: with the user's (shared between runs), the other arm's library
    # would be there from the last run.
    monkeypatch.setenv("CATCHMAP_CACHE", str(tmp_path))
    FastMapping(mapping)
    libraries = sorted(cache_dir().glob("catchmap_cycle_*.so"))
    assert libraries
    FastMapping(mapping)
    assert sorted(cache_dir().glob("catchmap_cycle_*.so")) == libraries
    # Another arm (here: other rotor inertias) gets its own library.
    other = Robot()
    other.model.armature[:] = 0.5
    FastMapping(Mapping(other, mapping.spec))
    assert len(sorted(cache_dir().glob("catchmap_cycle_*.so"))) == len(libraries) + 1


def test_fast_trace_equals_reference_trace(mapping):
    throw = generate_throws(1, seed=10)[0]
    states = flight_states(throw)
    a = trace_throw(mapping, states)
    b = trace_throw(mapping, states, fast=FastTrace(mapping))
    np.testing.assert_allclose(b.q_map, a.q_map, atol=1e-12)
    np.testing.assert_allclose(b.qdd_map, a.qdd_map, atol=1e-9)
    assert a.t_catch_s == pytest.approx(b.t_catch_s, abs=1e-12)
