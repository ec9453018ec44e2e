"""The ball's flight through air: gravity, quadratic drag and Magnus lift, integrated with RK4;
a throw's ball state on a regular grid."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from catchmap import _core
from catchmap.ball.params import DEFAULT_BALL, BallParams
from catchmap.ball.throw import Throw
from catchmap.errors import InvalidParameter


def ball_model(ball: BallParams) -> tuple[float, ...]:
    """The core's ``BallModel`` of a ball (``core/include/catchmap/ball.hpp``): minus the
    drag per speed², minus gravity, the Magnus coefficient (0: no lift) and the spin
    [rad/s]."""
    magnus = ball.magnus_per_spin if ball.lift_coefficient > 0 else 0.0
    return (-ball.drag_per_speed2, -ball.gravity, magnus, *(float(w) for w in ball.spin))


def acceleration(
    v_world: np.ndarray, ball: BallParams = DEFAULT_BALL, extra: np.ndarray | None = None
) -> np.ndarray:
    """Ball acceleration in flight in [m/s²] for velocities [m/s] of shape (..., 3).

    Gravity, quadratic drag −k|v|v and, if the lift coefficient is set, the Magnus term
    k_M ω × v with the ball's (constant) spin ω; plus ``extra`` (e.g. a gust) [m/s²].
    """
    v = np.asarray(v_world, dtype=float)
    if v.shape == (3,) and extra is None:
        try:
            accel = _accel_of(ball)
        except TypeError:  # a ball that cannot be hashed (e.g. its spin given as a list)
            accel = _Accel(ball, None)
        return np.array(accel(*v.tolist()))
    if v.shape == (3,) and np.shape(extra) == (3,):
        return np.array(_Accel(ball, extra)(*v.tolist()))
    # |v| as np.linalg.norm(v, axis=-1, keepdims=True) sums it, (x² + y²) + z², without the
    # cost of a reduction along a 3-long axis (bit for bit: tests/test_speed.py).
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    speed = np.sqrt((x * x + y * y) + z * z)[..., None]
    a = -ball.drag_per_speed2 * speed * v
    a[..., 2] -= ball.gravity
    if ball.lift_coefficient > 0:
        a += ball.magnus_per_spin * np.cross(np.asarray(ball.spin, dtype=float), v)
    if extra is not None:
        a += extra
    return a


def integrate_flight(
    p0_world: np.ndarray,
    v0_world: np.ndarray,
    duration_s: float,
    dt_s: float = 1e-3,
    substeps: int = 4,
    ball: BallParams = DEFAULT_BALL,
    extra_accel: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate free flight with classical Runge-Kutta 4, batched over leading axes.

    Args:
        p0_world: initial positions in [m], shape (..., 3).
        v0_world: initial velocities in [m/s], shape (..., 3).
        duration_s: flight time to cover in [s].
        dt_s: output sample period in [s].
        substeps: RK4 steps per output sample (4 at 1 kHz: error far below 1 µm).
        extra_accel: a constant acceleration on top of the flight's own [m/s²], (..., 3).

    Returns:
        t_s of shape (k,), positions and velocities of shape (k, ..., 3), from t = 0.
    """
    if not (dt_s > 0 and duration_s >= 0 and substeps >= 1):
        raise InvalidParameter("flight integration needs dt > 0, duration >= 0, substeps >= 1")
    p = np.array(p0_world, dtype=float)
    v = np.array(v0_world, dtype=float)
    n = round(duration_s / dt_s)
    h = dt_s / substeps
    if p.shape == v.shape == (3,) and (extra_accel is None or np.shape(extra_accel) == (3,)):
        ps, vs = _rk4_one(p.tolist(), v.tolist(), n, substeps, h, _Accel(ball, extra_accel))
        return np.arange(n + 1) * dt_s, ps, vs
    ps = np.empty((n + 1, *p.shape))
    vs = np.empty((n + 1, *v.shape))
    ps[0], vs[0] = p, v
    for k in range(1, n + 1):
        p, v = _rk4_steps(p, v, h, substeps, lambda u: acceleration(u, ball, extra_accel))
        ps[k], vs[k] = p, v
    return np.arange(n + 1) * dt_s, ps, vs


def _rk4_steps(p, v, h: float, steps: int, accel):
    """``steps`` classical RK4 steps of length h [s] of positions and velocities (arrays,
    batched) under ``accel(v)``: the new (p, v)."""
    for _ in range(steps):
        a1 = accel(v)
        v2 = v + 0.5 * h * a1
        a2 = accel(v2)
        v3 = v + 0.5 * h * a2
        a3 = accel(v3)
        v4 = v + h * a3
        a4 = accel(v4)
        p = p + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return p, v


@functools.lru_cache(maxsize=32)
def _accel_of(ball: BallParams) -> _Accel:
    """The :class:`_Accel` of one ball without an extra acceleration, made once."""
    return _Accel(ball, None)


class _Accel:
    """:func:`acceleration` of one ball, on the three components of one velocity as floats:
    the same operations in the same order as the array form (|v| summed x², y², z² in
    turn, as NumPy reduces three terms; ω × v term for term as ``np.cross``), bit for bit,
    without an array per operation."""

    def __init__(self, ball: BallParams, extra) -> None:
        self.k, self.g = -ball.drag_per_speed2, ball.gravity
        self.magnus = ball.magnus_per_spin if ball.lift_coefficient > 0 else None
        self.w = [float(x) for x in np.asarray(ball.spin, dtype=float)]
        self.extra = None if extra is None else [float(x) for x in np.asarray(extra)]

    def __call__(self, x: float, y: float, z: float) -> list[float]:
        c = self.k * math.sqrt(x * x + y * y + z * z)
        a = [c * x, c * y, c * z - self.g]
        if self.magnus is not None:
            (w0, w1, w2), m = self.w, self.magnus
            a = [
                a[0] + m * (w1 * z - w2 * y),
                a[1] + m * (w2 * x - w0 * z),
                a[2] + m * (w0 * y - w1 * x),
            ]
        if self.extra is not None:
            a = [a[0] + self.extra[0], a[1] + self.extra[1], a[2] + self.extra[2]]
        return a


def _rk4_one(p: list, v: list, n: int, substeps: int, h: float, accel: _Accel):
    """:func:`integrate_flight` of one ball on floats, operation for operation the same."""
    ps, vs = [p], [v]
    for _ in range(n):
        for _ in range(substeps):
            p, v = rk4_step(p, v, h, accel)
        ps.append(p), vs.append(v)
    return np.array(ps), np.array(vs)


def rk4_step(p: list, v: list, h: float, accel: _Accel) -> tuple[list, list]:
    """One classical RK4 step of length ``h`` [s] of one ball's flight on floats: the new
    (position [m], velocity [m/s]), three floats each."""
    hh, h6 = 0.5 * h, h / 6.0
    a1 = accel(*v)
    v2 = [v[i] + hh * a1[i] for i in range(3)]
    a2 = accel(*v2)
    v3 = [v[i] + hh * a2[i] for i in range(3)]
    a3 = accel(*v3)
    v4 = [v[i] + h * a3[i] for i in range(3)]
    a4 = accel(*v4)
    p = [p[i] + h6 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]) for i in range(3)]
    v = [v[i] + h6 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]) for i in range(3)]
    return p, v


def _hermite(p0, v0, p1, v1, h, u):
    """Cubic Hermite interpolation at fraction u in [0, 1] of a step of length h [s]."""
    u2, u3 = u * u, u * u * u
    return (
        (2 * u3 - 3 * u2 + 1) * p0
        + (u3 - 2 * u2 + u) * h * v0
        + (-2 * u3 + 3 * u2) * p1
        + (u3 - u2) * h * v1
    )


def crossing_of_plane_x(
    t_s: np.ndarray, p_world: np.ndarray, v_world: np.ndarray, x_plane: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Where flights first cross the plane x = x_plane moving toward −x.

    Args:
        t_s: shape (k,); p_world, v_world: shape (k, b, 3); x_plane: shape (b,) in [m].

    Returns:
        crossing times in [s] (NaN if never crossed), shape (b,), and points, shape (b, 3).
    """
    x = p_world[..., 0] - x_plane
    below = x <= 0
    first = np.argmax(below, axis=0)
    crossed = below[first, np.arange(x.shape[1])] & (first > 0)
    k1 = np.maximum(first, 1)
    k0 = k1 - 1
    b = np.arange(x.shape[1])
    before = (p_world[k0, b], v_world[k0, b], x[k0, b])
    after = (p_world[k1, b], v_world[k1, b], x[k1, b])
    return _refined_crossing(t_s[k0], t_s[1] - t_s[0], before, after, x_plane, crossed)


def first_crossing_x(
    p0_world: np.ndarray,
    v0_world: np.ndarray,
    duration_s: float,
    x_plane: np.ndarray,
    dt_s: float = 1e-3,
    substeps: int = 4,
    ball: BallParams = DEFAULT_BALL,
) -> tuple[np.ndarray, np.ndarray]:
    """``crossing_of_plane_x(*integrate_flight(p0, v0, duration_s, dt_s, substeps, ball),
    x_plane)``, the same numbers, without keeping the flights: integrated sample by sample
    (the same operations), each flight's samples about its first crossing kept, and
    stopped once every flight has crossed (memory O(b) instead of O(k b)).

    Args:
        p0_world, v0_world: initial positions [m] and velocities [m/s], shape (b, 3).
        x_plane: shape (b,) [m]. The others as :func:`integrate_flight`.
    """
    p = np.array(p0_world, dtype=float)
    v = np.array(v0_world, dtype=float)
    n, h = round(duration_s / dt_s), dt_s / substeps
    if p.ndim != 2 or n < 1:
        t, ps, vs = integrate_flight(p, v, duration_s, dt_s, substeps, ball)
        return crossing_of_plane_x(t, ps, vs, x_plane)
    x = p[:, 0] - x_plane
    first = np.zeros(len(p), dtype=int)  # np.argmax's answer: 0 where never below
    found = x <= 0  # below at the start: first stays 0, not a crossing
    before, after = (p, v, x), None
    for k in range(1, n + 1):
        previous = (p, v, x)
        p, v = _rk4_steps(p, v, h, substeps, lambda u: acceleration(u, ball))
        x = p[:, 0] - x_plane
        if after is None:
            after = tuple(a.copy() for a in (p, v, x))  # samples 0 and 1: first = 0
            before = tuple(a.copy() for a in before)
        new = (x <= 0) & ~found
        if new.any():
            first[new], found = k, found | new
            for kept, was in zip(before, previous, strict=True):
                kept[new] = was[new]
            for kept, now in zip(after, (p, v, x), strict=True):
                kept[new] = now[new]
        if found.all():
            break
    t_k0 = (np.maximum(first, 1) - 1) * dt_s  # (np.arange(n + 1) * dt_s)[k0]
    return _refined_crossing(t_k0, dt_s, before, after, x_plane, found & (first > 0))


def _refined_crossing(t_k0, h, before, after, x_plane, crossed):
    """:func:`crossing_of_plane_x` from each flight's samples (p, v, x − x_plane) before
    and after its first crossing, ``t_k0`` the earlier's time [s], ``h`` the period [s]."""
    (p0, v0, x0), (p1, v1, x1) = before, after
    # Refine the fraction u with a few Newton steps on the cubic's x-coordinate.
    u = x0 / (x0 - x1)
    for _ in range(8):
        xu = _hermite(p0[:, 0], v0[:, 0], p1[:, 0], v1[:, 0], h, u) - x_plane
        du = 1e-7
        dx = (_hermite(p0[:, 0], v0[:, 0], p1[:, 0], v1[:, 0], h, u + du) - x_plane - xu) / du
        u = np.clip(u - xu / dx, 0.0, 1.0)
    points = _hermite(p0, v0, p1, v1, h, u[:, None])
    times = np.where(crossed, t_k0 + u * h, np.nan)
    points[~crossed] = np.nan
    return times, points


@dataclass(frozen=True)
class FlightStates:
    """A throw's ball state on a regular grid.

    Attributes:
        t_s: times in [s], shape (k,). p, v, a: position [m], velocity [m/s] and
        acceleration [m/s²], shape (k, 3).
    """

    t_s: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray


def fly(throw: Throw, duration_s: float, dt_s: float = 1e-3) -> FlightStates:
    """A generated throw's true flight from its release state: its own ball (drag, mass,
    radius, spin), its gust and its deflection, sampled every ``dt_s`` for ``duration_s``
    (see :func:`fly_many`)."""
    t, p, v, a = _fly_one(throw, round(duration_s / dt_s), dt_s)
    return FlightStates(t + float(throw.t_s[0]), p, v, a)


def fly_many(throws: list[Throw], duration_s: float, dt_s: float = 1e-3):
    """The true flights of generated throws, each by the core's integrator (RK4 with 4
    substeps per sample, :func:`fly`).

    Events fall on the sample grid: a deflection at sample time t turns the velocity
    reported at t and after; a gust blows over the samples it covers.

    Returns:
        t_s from each throw's release, shape (k,); positions [m], velocities [m/s] and
        accelerations [m/s²], shape (k, b, 3).
    """
    n = round(duration_s / dt_s)
    flights = [_fly_one(throw, n, dt_s) for throw in throws]
    t = np.arange(n + 1) * dt_s
    if not flights:
        return (t, *(np.empty((n + 1, 0, 3)) for _ in range(3)))
    return (t, *(np.stack([f[k] for f in flights], axis=1) for k in (1, 2, 3)))


def _fly_one(throw: Throw, n: int, dt_s: float):
    """One generated throw's true flight by the core (``catchmap._core.fly``,
    core/src/flight.cpp): (t_s, p, v, a) with shapes (n+1,) and (n+1, 3)."""
    ball = throw.ball or DEFAULT_BALL
    gust, gust_on, turn, rotation = _events([throw], n, dt_s)
    x = np.concatenate(
        [
            np.asarray(throw.p_world[0], dtype=float),
            np.asarray(throw.v_release, dtype=float),
            ball_model(ball),
            gust[0],
            rotation[0].ravel(),
        ]
    )
    on = np.ascontiguousarray(gust_on[:, 0], dtype=np.uint8)
    out = np.empty((n + 1, 9))
    _core.fly(x, n, dt_s, int(turn[0]), on, out)
    return np.arange(n + 1) * dt_s, out[:, :3].copy(), out[:, 3:6].copy(), out[:, 6:].copy()


def _events(throws: list[Throw], n: int, dt_s: float):
    """Per throw: the gust's acceleration (b, 3), whether it blows at each sample (n+1, b),
    the sample index of the deflection (b,; -1 for none) and its rotation (b, 3, 3)."""
    b = len(throws)
    gust = np.zeros((b, 3))
    gust_on = np.zeros((n + 1, b), dtype=bool)
    turn = np.full(b, -1)
    rotation = np.tile(np.eye(3), (b, 1, 1))
    for j, throw in enumerate(throws):
        t0 = float(throw.t_s[0])
        if throw.gust is not None:
            i0 = round((throw.gust.t_s - t0) / dt_s)
            i1 = round((throw.gust.t_s + throw.gust.duration_s - t0) / dt_s)
            gust[j] = throw.gust.accel
            gust_on[max(i0, 0) : max(i1, 0), j] = True
        if throw.deflection is not None:
            turn[j] = round((throw.deflection.t_s - t0) / dt_s)
            rotation[j] = np.asarray(throw.deflection.rotation)
    return gust, gust_on, turn, rotation


def flight_states(
    throw: Throw, ball: BallParams = DEFAULT_BALL, rate_hz: float = 1000.0
) -> FlightStates:
    """Position, velocity and acceleration of a throw's ball at ``rate_hz`` over its samples.

    A generated throw is flown by its own dynamics (:func:`fly`). A recorded one is its
    samples as given, interpolated (:class:`catchmap.ball.replay.Replay`, gaps bridged
    smoothly): nothing is refitted to a model. Its acceleration is the nominal flight
    model's at that velocity (``ball``), as the estimator would report it, not the
    second derivative of measurement noise.
    """
    if throw.generated:
        return fly(throw, float(throw.t_s[-1] - throw.t_s[0]), 1.0 / rate_hz)
    from catchmap.ball.replay import Replay

    t, p, v, _ = Replay(throw).grid(1.0 / rate_hz)
    return FlightStates(t, p, v, acceleration(v, ball))


class FlightPredictor:
    """A ball's flight predicted from a state under a ball model: ``fly``'s integrator
    (the core's, RK4 with 4 substeps a sample) on a calm flight, into an array this
    object owns (no allocation a call).

    Args:
        ball: the model the flight is predicted with (an estimator's nominal ball).
        n: samples after the first. dt_s: their spacing [s].

    After :meth:`predict`, ``states`` holds (p [m], v [m/s], a [m/s²]) per sample, shape
    (n + 1, 9), the first row the state given; overwritten by the next call.
    """

    def __init__(self, ball: BallParams, n: int, dt_s: float) -> None:
        self.ball, self.n, self.dt_s = ball, int(n), float(dt_s)
        self.states = np.zeros((self.n + 1, 9))
        self._x = np.zeros(24)
        self._x[6:12] = ball_model(ball)
        self._x[15:24] = np.eye(3).ravel()
        self._calm = np.zeros(self.n + 1, dtype=np.uint8)

    def predict(self, p, v) -> np.ndarray:
        """The flight from position ``p`` [m] and velocity ``v`` [m/s]: ``states``."""
        x = self._x
        x[0:3], x[3:6] = p, v
        _core.fly(x, self.n, self.dt_s, -1, self._calm, self.states)
        return self.states
