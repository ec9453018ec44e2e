"""The core's ball flight (core/src/flight.cpp, ``catchmap._core.fly``) against the
mathematics: closed forms where there are, the model's terms where not."""

import math

import numpy as np
import pytest

from catchmap import _core

G = 9.81


def _params(p0, v0, drag=0.0, k_mag=0.0, spin=(0, 0, 0), gust=(0, 0, 0), rotation=None):
    turn = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    return np.concatenate([p0, v0, [-drag, -G, k_mag], spin, gust, turn.ravel()]).astype(float)


def _fly(x, n, dt=1e-3, turn=-1, on=None):
    out = np.empty((n + 1, 9))
    flags = np.zeros(n + 1, dtype=np.uint8) if on is None else np.asarray(on, dtype=np.uint8)
    _core.fly(x, n, dt, turn, flags, out)
    return out


def test_without_drag_the_flight_is_the_parabola():
    """RK4 is exact on a polynomial of degree two: the parabola to rounding."""
    p0, v0 = np.array([3.0, 0.2, 1.5]), np.array([-8.0, 0.5, 3.0])
    out = _fly(_params(p0, v0), 800)
    t = np.arange(801)[:, None] * 1e-3
    g = np.array([0.0, 0.0, -G])
    np.testing.assert_allclose(out[:, :3], p0 + v0 * t + 0.5 * g * t * t, atol=1e-12)
    np.testing.assert_allclose(out[:, 3:6], v0 + g * t, atol=1e-12)
    np.testing.assert_allclose(out[:, 6:], np.broadcast_to(g, (801, 3)), atol=0)


def test_a_drop_with_quadratic_drag_reaches_its_terminal_speed():
    """From rest, v(t) = -v_t tanh(g t / v_t), v_t = sqrt(g / k)."""
    k = 0.02
    out = _fly(_params([0, 0, 10.0], [0, 0, 0.0], drag=k), 2000)
    t = np.arange(2001) * 1e-3
    vt = math.sqrt(G / k)
    np.testing.assert_allclose(out[:, 5], -vt * np.tanh(G * t / vt), rtol=0, atol=1e-10)
    z = 10.0 - vt**2 / G * np.log(np.cosh(G * t / vt))
    np.testing.assert_allclose(out[:, 2], z, rtol=0, atol=1e-10)


def test_every_familys_flights_are_the_golden_ones_bit_for_bit():
    """A golden record of the move: the flights of two throws of every family (seed 23) as
    ``ball/flight.c`` flew them before the core (the same digest from both, 2026-12-24).
    Any change to the core's arithmetic, or a compiler fusing its multiply-adds, shows."""
    import hashlib

    from catchmap.ball import flight
    from catchmap.ball.scenarios import SCENARIOS, generate_throws

    digest = hashlib.sha256()
    for family in SCENARIOS:
        for throw in generate_throws(2, seed=23, scenario=family):
            n = round(float(throw.t_s[-1] - throw.t_s[0]) / 1e-3)
            for samples in flight._fly_one(throw, n, 1e-3)[1:]:
                digest.update(np.ascontiguousarray(samples).tobytes())
    assert digest.hexdigest() == GOLDEN


GOLDEN = "c710e5eaf8e902fd0254c13eb275088574491871c5fec6010c028b967f876800"


def test_the_magnus_gust_and_drag_terms_are_the_models():
    v0, w = np.array([-9.0, 1.0, 2.0]), np.array([3.0, -20.0, 5.0])
    k, k_mag, gust = 0.015, 0.002, np.array([0.5, -1.0, 0.2])
    on = np.zeros(11, dtype=np.uint8)
    on[5:] = 1
    out = _fly(_params([3.0, 0, 1.5], v0, k, k_mag, w, gust), 10, on=on)
    for row, blowing in ((out[0], False), (out[4], False), (out[5], True), (out[7], True)):
        v = row[3:6]
        a = -k * np.linalg.norm(v) * v + [0, 0, -G] + k_mag * np.cross(w, v)
        np.testing.assert_allclose(row[6:], a + (gust if blowing else 0.0), atol=1e-12)


def test_a_deflection_turns_the_velocity_at_its_sample():
    c, s = math.cos(0.4), math.sin(0.4)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    p0, v0 = [3.0, 0.0, 1.5], [-8.0, 0.0, 2.0]
    calm = _fly(_params(p0, v0, drag=0.01), 100)
    turned = _fly(_params(p0, v0, drag=0.01, rotation=turn), 100, turn=40)
    np.testing.assert_array_equal(turned[:40], calm[:40])
    np.testing.assert_allclose(turned[40, 3:6], turn @ calm[40, 3:6], atol=1e-14)
    np.testing.assert_array_equal(turned[40, :3], calm[40, :3])
    # After the turn the ball flies on from its turned state, as a flight started there.
    after = _fly(_params(turned[40, :3], turned[40, 3:6], drag=0.01), 60)
    np.testing.assert_array_equal(turned[40:], after)


def test_arrays_of_another_type_or_layout_are_refused_not_copied():
    """A copy of ``out`` would be written and dropped: a wrong dtype or layout is an error."""
    x, on = _params([3.0, 0, 1.5], [-8.0, 0, 2.0]), np.zeros(11, dtype=np.uint8)
    for out in (
        np.zeros((11, 9), dtype=np.float32),
        np.zeros((9, 11)).T,
        np.zeros((11, 18))[:, ::2],
    ):
        with pytest.raises(TypeError):
            _core.fly(x, 10, 1e-3, -1, on, out)
    with pytest.raises(TypeError):
        _core.fly(x.astype(np.float32), 10, 1e-3, -1, on, np.zeros((11, 9)))


@pytest.mark.parametrize(
    "x_size, n, on_size, rows",
    [(23, 10, 11, 11), (24, 10, 10, 11), (24, 10, 11, 12), (24, -1, 0, 0)],
)
def test_wrong_shapes_are_refused_not_written_past(x_size, n, on_size, rows):
    out = np.zeros((rows, 9))
    with pytest.raises(ValueError, match="fly: x needs 24 values"):
        _core.fly(np.zeros(x_size), n, 1e-3, -1, np.zeros(on_size, dtype=np.uint8), out)
    assert not out.any()


def test_the_first_entry_into_a_sphere_is_the_parabola_s():
    """A drag-free flight is a parabola, which RK4 and the step's cubic Hermite curve hold
    exactly: the entry time is the quartic's first root, to the bisection's 2⁻³⁰ of a step."""
    model = np.array([0.0, -G, 0.0, 0.0, 0.0, 0.0])
    center, radius = np.array([0.2, 0.1, 1.2]), 0.75
    out = np.empty(7)
    for p0, v0 in (([3.0, 0.2, 1.5], [-8.0, 0.0, 1.0]), ([2.5, -0.4, 1.0], [-6.0, 0.8, 2.0])):
        p0, v0 = np.array(p0), np.array(v0)
        assert _core.first_entry(model, p0, v0, center, radius, 750, 2e-3, out)
        d = p0 - center  # |d + v t - g t² z / 2|² = r², in powers of t
        a2 = np.array([0.0, 0.0, -G / 2])
        quartic = [a2 @ a2, 2 * v0 @ a2, v0 @ v0 + 2 * d @ a2, 2 * d @ v0, d @ d - radius**2]
        t = min(r.real for r in np.roots(quartic) if abs(r.imag) < 1e-9 and r.real > 0)
        assert out[0] == pytest.approx(t, abs=1e-9)
        np.testing.assert_allclose(out[1:4], p0 + v0 * t + a2 * t * t, atol=1e-8)
        np.testing.assert_allclose(out[4:7], v0 + 2 * a2 * t, atol=1e-6)
    inside, away = center + 0.1, np.array([3.0, 0.0, 1.0])
    assert not _core.first_entry(
        model, inside, np.array([1.0, 0, 0]), center, radius, 750, 2e-3, out
    )
    assert not _core.first_entry(model, away, np.array([5.0, 0, 0]), center, radius, 750, 2e-3, out)
    # A slow ball falls below the floor first; with drag (k = -0.01) the ball arrives later.
    low, slow = np.array([3.0, 0.0, 0.3]), np.array([-1.0, 0.0, 0.0])
    assert not _core.first_entry(model, low, slow, center, radius, 750, 2e-3, out)
    p0, v0 = np.array([3.0, 0.2, 1.5]), np.array([-8.0, 0.0, 1.0])
    _core.first_entry(model, p0, v0, center, radius, 750, 2e-3, out)
    calm = out[0]
    drag = np.array([-0.01, -G, 0.0, 0.0, 0.0, 0.0])
    assert _core.first_entry(drag, p0, v0, center, radius, 750, 2e-3, out) and out[0] > calm + 1e-3
    assert not _core.first_entry(model, p0, v0, center, radius, 100, 2e-3, out)  # 0.2 s: short
    nan = np.array([np.nan, 0.0, 1.0])
    assert not _core.first_entry(model, nan, np.array([-5.0, 0, 0]), center, radius, 750, 2e-3, out)
