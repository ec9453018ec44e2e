"""Seeded throws of the paper's scenario, aimed with drag at points of the catching surface."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from catchmap.ball.flight import DEFAULT_BALL, BallParams, crossing_of_plane_x, integrate_flight
from catchmap.ball.throw import Throw
from catchmap.errors import InvalidParameter, UnreachableThrow


@dataclass(frozen=True)
class Scenario:
    """The paper's throws (DESIGN §2): a person throws from about 3 m at 8-10 m/s.

    Release points and speeds are drawn uniformly from the ranges below; each throw is
    aimed, with drag taken into account, at a point of the catching surface: the catch
    point l(q) with the elbow at ``q_alpha``, J3 at 0 and J1, J2 drawn from their ranges.

    Attributes:
        release_x, release_y, release_z: ranges of the release point in [m].
        speed: range of the release speed in [m/s].
        aim_q1, aim_q2: ranges of J1, J2 of the aim point on the catching surface [rad].
        q_alpha: elbow (J4) angle of the catching surface in [rad].
        rate_hz: sample rate of the generated throw in [Hz].
        x_end: the flight is sampled until the ball passes behind x = x_end [m]
            or reaches the floor.
    """

    release_x: tuple[float, float] = (2.8, 3.2)
    release_y: tuple[float, float] = (-0.3, 0.3)
    release_z: tuple[float, float] = (1.4, 1.8)
    speed: tuple[float, float] = (8.0, 10.0)
    aim_q1: tuple[float, float] = (-0.4, 0.4)
    aim_q2: tuple[float, float] = (0.1, 0.9)
    q_alpha: float = np.pi / 2
    rate_hz: float = 1000.0
    x_end: float = -0.5

    def __post_init__(self) -> None:
        for name in ("release_x", "release_y", "release_z", "speed", "aim_q1", "aim_q2"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise InvalidParameter(f"scenario range {name} must have low <= high")
        if self.speed[0] <= 0 or self.rate_hz <= 0:
            raise InvalidParameter("scenario speed and rate must be positive")


DEFAULT_SCENARIO = Scenario()


def aim_velocity(
    p_release: np.ndarray,
    p_aim: np.ndarray,
    speed: np.ndarray,
    ball: BallParams = DEFAULT_BALL,
    tol_m: float = 1e-9,
) -> np.ndarray:
    """Release velocities that carry balls through aim points, drag included (low arc).

    Newton's method on the direction (azimuth, elevation) at fixed speed, the residual being
    where the flight crosses the plane x = x_aim; started from the drag-free solution.

    Args:
        p_release: release points in [m], shape (b, 3).
        p_aim: aim points in [m], shape (b, 3), each nearer the arm (smaller x).
        speed: release speeds in [m/s], shape (b,).

    Returns:
        release velocities in [m/s], shape (b, 3).

    Raises:
        UnreachableThrow: a ball at that speed cannot pass through its aim point.
    """
    p0 = np.atleast_2d(np.asarray(p_release, dtype=float))
    pa = np.atleast_2d(np.asarray(p_aim, dtype=float))
    v = np.broadcast_to(np.asarray(speed, dtype=float), (p0.shape[0],))
    d = pa - p0
    if np.any(d[:, 0] >= 0):
        raise UnreachableThrow(
            "each aim point must lie nearer the arm (smaller x) than its release"
        )
    horizontal = np.hypot(d[:, 0], d[:, 1])
    g = ball.gravity
    disc = v**4 - g * (g * horizontal**2 + 2 * d[:, 2] * v**2)
    if np.any(disc < 0):
        raise UnreachableThrow("a release speed is too low to reach its aim point")
    theta = np.stack(
        [np.arctan2(d[:, 1], d[:, 0]), np.arctan((v**2 - np.sqrt(disc)) / (g * horizontal))],
        axis=1,
    )
    duration = 1.5 * float(np.max(horizontal / v)) + 0.1

    def residual(angles: np.ndarray) -> np.ndarray:
        az, el = angles[..., 0], angles[..., 1]
        vel = v[..., None] * np.stack(
            [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1
        )
        b = angles.shape[:-1]
        start = np.broadcast_to(p0, (*b, 3))
        t, ps, vs = integrate_flight(start.reshape(-1, 3), vel.reshape(-1, 3), duration, ball=ball)
        x_plane = np.broadcast_to(pa[:, 0], b).reshape(-1)
        _, points = crossing_of_plane_x(t, ps, vs, x_plane)
        target = np.broadcast_to(pa[:, 1:], (*b, 2)).reshape(-1, 2)
        return (points[:, 1:] - target).reshape(*b, 2)

    eps = 1e-6
    for _ in range(12):
        # Evaluate the point and its two finite-difference neighbours in one batch.
        batch = np.stack([theta, theta + [eps, 0.0], theta + [0.0, eps]])
        r = residual(batch)
        if np.all(np.abs(r[0]) < tol_m):
            break
        jac = np.stack([(r[1] - r[0]) / eps, (r[2] - r[0]) / eps], axis=-1)
        theta = theta - np.linalg.solve(jac, r[0][..., None])[..., 0]
    else:
        r0 = residual(theta[None])[0]
        if not np.all(np.abs(r0) < 1e3 * tol_m):
            raise UnreachableThrow("aiming a throw did not converge; check the scenario ranges")
    az, el = theta[:, 0], theta[:, 1]
    return v[:, None] * np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], 1)


def catch_surface_point(robot, q1: np.ndarray, q2: np.ndarray, q_alpha: float) -> np.ndarray:
    """Catch points l(q1, q2, 0, q_alpha) of the catching surface in [m], shape (b, 3)."""
    return np.array(
        [robot.catch_position(np.array([a, b, 0.0, q_alpha])) for a, b in zip(q1, q2, strict=True)]
    )


def generate_throws(
    n: int,
    seed: int = 0,
    scenario: Scenario = DEFAULT_SCENARIO,
    ball: BallParams = DEFAULT_BALL,
    robot=None,
) -> list[Throw]:
    """Seeded throws of the paper's scenario, each sampled from release at ``rate_hz``.

    Throw ``k`` of seed ``s`` depends only on (s, k): the first throws of a larger set are
    the same throws.
    """
    if n < 1:
        raise InvalidParameter(f"number of throws must be at least 1, got {n}")
    if robot is None:
        from catchmap.arm.robot import Robot

        robot = Robot()
    draws = np.array([np.random.default_rng([seed, k]).random(6) for k in range(n)])

    def span(rng_range, u):
        return rng_range[0] + (rng_range[1] - rng_range[0]) * u

    sc = scenario
    p_release = np.stack(
        [
            span(sc.release_x, draws[:, 0]),
            span(sc.release_y, draws[:, 1]),
            span(sc.release_z, draws[:, 2]),
        ],
        axis=1,
    )
    speed = span(sc.speed, draws[:, 3])
    p_aim = catch_surface_point(
        robot, span(sc.aim_q1, draws[:, 4]), span(sc.aim_q2, draws[:, 5]), sc.q_alpha
    )
    v_release = aim_velocity(p_release, p_aim, speed, ball)
    dt = 1.0 / sc.rate_hz
    # Slower than half the release speed the ball would be long on the floor.
    duration = float(np.max((p_release[:, 0] - sc.x_end) / (0.5 * speed)))
    t, ps, _ = integrate_flight(p_release, v_release, duration, dt, ball=ball)
    throws = []
    for k in range(n):
        gone = (ps[:, k, 0] < sc.x_end) | (ps[:, k, 2] < ball.radius)
        end = int(np.argmax(gone)) if gone.any() else len(t)
        throws.append(
            Throw(
                t[:end],
                ps[:end, k],
                name=f"seed{seed}-{k:04d}",
                p_aim=p_aim[k],
                v_release=v_release[k],
            )
        )
    return throws
