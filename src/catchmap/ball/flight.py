"""The ball's flight through air: gravity, quadratic drag and Magnus lift, integrated with RK4;
a throw's ball state on a regular grid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from catchmap.ball.throw import Throw
from catchmap.errors import InvalidParameter, UnreachableThrow


@dataclass(frozen=True)
class BallParams:
    """The ball and the air it flies through (DESIGN §2: rubber ball of the paper).

    Attributes:
        radius: [m]. mass: [kg]. drag_coefficient: C_d [-]. air_density: [kg/m³].
        gravity: magnitude of g in [m/s²], acting along −z.
        lift_coefficient: Magnus lift per unit spin ratio C_L/(rω/|v|) [-]; 0 disables it.
        spin: angular velocity of the ball in the world frame [rad/s], shape (3,).
    """

    radius: float = 0.04
    mass: float = 0.06
    drag_coefficient: float = 0.5
    air_density: float = 1.2
    gravity: float = 9.81
    lift_coefficient: float = 0.0
    spin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("radius", "mass", "air_density", "gravity"):
            if not getattr(self, name) > 0:
                raise InvalidParameter(f"ball {name} must be positive, got {getattr(self, name)}")
        if self.drag_coefficient < 0 or self.lift_coefficient < 0:
            raise InvalidParameter("ball drag and lift coefficients must be non-negative")

    @property
    def drag_per_speed2(self) -> float:
        """k in a_drag = −k |v| v, [1/m]: ρ C_d A / (2 m)."""
        area = np.pi * self.radius**2
        return 0.5 * self.air_density * self.drag_coefficient * area / self.mass

    @property
    def magnus_per_spin(self) -> float:
        """k_M in a_Magnus = k_M ω × v, [-]: ρ C_L A r / (2 m) for C_L ∝ r|ω|/|v|."""
        area = np.pi * self.radius**2
        return 0.5 * self.air_density * self.lift_coefficient * area * self.radius / self.mass


DEFAULT_BALL = BallParams()


def acceleration(v_world: np.ndarray, ball: BallParams = DEFAULT_BALL) -> np.ndarray:
    """Ball acceleration in flight in [m/s²] for velocities [m/s] of shape (..., 3).

    Gravity, quadratic drag −k|v|v and, if the lift coefficient is set, the Magnus term
    k_M ω × v with the ball's (constant) spin ω.
    """
    v = np.asarray(v_world, dtype=float)
    speed = np.linalg.norm(v, axis=-1, keepdims=True)
    a = -ball.drag_per_speed2 * speed * v
    a[..., 2] -= ball.gravity
    if ball.lift_coefficient > 0:
        a += ball.magnus_per_spin * np.cross(np.asarray(ball.spin, dtype=float), v)
    return a


def integrate_flight(
    p0_world: np.ndarray,
    v0_world: np.ndarray,
    duration_s: float,
    dt_s: float = 1e-3,
    substeps: int = 4,
    ball: BallParams = DEFAULT_BALL,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate free flight with classical Runge-Kutta 4, batched over leading axes.

    Args:
        p0_world: initial positions in [m], shape (..., 3).
        v0_world: initial velocities in [m/s], shape (..., 3).
        duration_s: flight time to cover in [s].
        dt_s: output sample period in [s].
        substeps: RK4 steps per output sample (4 at 1 kHz: error far below 1 µm).

    Returns:
        t_s of shape (k,), positions and velocities of shape (k, ..., 3), from t = 0.
    """
    if not (dt_s > 0 and duration_s >= 0 and substeps >= 1):
        raise InvalidParameter("flight integration needs dt > 0, duration >= 0, substeps >= 1")
    p = np.array(p0_world, dtype=float)
    v = np.array(v0_world, dtype=float)
    n = round(duration_s / dt_s)
    h = dt_s / substeps
    ps = np.empty((n + 1, *p.shape))
    vs = np.empty((n + 1, *v.shape))
    ps[0], vs[0] = p, v
    for k in range(1, n + 1):
        for _ in range(substeps):
            a1 = acceleration(v, ball)
            v2 = v + 0.5 * h * a1
            a2 = acceleration(v2, ball)
            v3 = v + 0.5 * h * a2
            a3 = acceleration(v3, ball)
            v4 = v + h * a3
            a4 = acceleration(v4, ball)
            p = p + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        ps[k], vs[k] = p, v
    return np.arange(n + 1) * dt_s, ps, vs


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
    p0, p1 = p_world[k0, b], p_world[k1, b]
    v0, v1 = v_world[k0, b], v_world[k1, b]
    h = t_s[1] - t_s[0]
    # Refine the fraction u with a few Newton steps on the cubic's x-coordinate.
    u = x[k0, b] / (x[k0, b] - x[k1, b])
    for _ in range(8):
        xu = _hermite(p0[:, 0], v0[:, 0], p1[:, 0], v1[:, 0], h, u) - x_plane
        du = 1e-7
        dx = (_hermite(p0[:, 0], v0[:, 0], p1[:, 0], v1[:, 0], h, u + du) - x_plane - xu) / du
        u = np.clip(u - xu / dx, 0.0, 1.0)
    points = _hermite(p0, v0, p1, v1, h, u[:, None])
    times = np.where(crossed, t_s[k0] + u * h, np.nan)
    points[~crossed] = np.nan
    return times, points


@dataclass(frozen=True)
class FlightStates:
    """A throw's ball state on a regular grid: what ideal vision would report.

    Attributes:
        t_s: times in [s], shape (k,). p, v, a: position [m], velocity [m/s] and
        acceleration [m/s²], shape (k, 3). fit_rms_m: for recorded throws, the RMS gap
        between the fitted flight and the samples [m] (0 for generated throws).
    """

    t_s: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    fit_rms_m: float = 0.0


def flight_states(
    throw: Throw, ball: BallParams = DEFAULT_BALL, rate_hz: float = 1000.0
) -> FlightStates:
    """Position, velocity and acceleration of a throw's ball at ``rate_hz`` from its start.

    A generated throw is integrated from its release state. A recorded one has its initial
    state fitted to the valid samples by least squares through the flight model (so its
    velocity and acceleration are the model's, not differentiated noise).

    Raises:
        UnreachableThrow: a recorded throw too short or too erratic to fit (RMS > 2 cm).
    """
    dt = 1.0 / rate_hz
    duration = float(throw.t_s[-1] - throw.t_s[0])
    if throw.v_release is not None:
        p0, v0, rms = throw.p_world[0], throw.v_release, 0.0
    else:
        p0, v0, rms = _fit_release(throw, ball)
    t, p, v = integrate_flight(p0, v0, duration, dt_s=dt, ball=ball)
    return FlightStates(t + throw.t_s[0], p, v, acceleration(v, ball), rms)


def _fit_release(throw: Throw, ball: BallParams) -> tuple[np.ndarray, np.ndarray, float]:
    from scipy.optimize import least_squares

    valid = np.all(np.isfinite(throw.p_world), axis=1)
    t = throw.t_s[valid] - throw.t_s[0]
    p = throw.p_world[valid]
    if len(t) < 6 or t[-1] - t[0] < 0.05:
        raise UnreachableThrow(f"throw {throw.name!r} has too few valid samples to fit a flight")
    # Drag-free fit as the starting point: p = p0 + v0 t - g t^2 / 2, linear in (p0, v0).
    design = np.column_stack([np.ones_like(t), t])
    target = p.copy()
    target[:, 2] += 0.5 * ball.gravity * t**2
    coef = np.linalg.lstsq(design, target, rcond=None)[0]
    dt = 1e-3
    grid = np.arange(0.0, t[-1] + 2 * dt, dt)

    def residual(x):
        _, ps, _ = integrate_flight(x[:3], x[3:], grid[-1], dt_s=dt, substeps=1, ball=ball)
        return np.concatenate([np.interp(t, grid[: len(ps)], ps[:, k]) - p[:, k] for k in range(3)])

    fit = least_squares(residual, np.concatenate([coef[0], coef[1]]), method="lm")
    rms = float(np.sqrt(np.mean(fit.fun**2)))
    if rms > 0.02:
        raise UnreachableThrow(
            f"throw {throw.name!r} does not follow a ball flight (fit RMS {rms * 1e3:.0f} mm)"
        )
    # The fitted state is the ball's at the throw's first time stamp (t = 0 of the grid).
    return fit.x[:3], fit.x[3:], rms
