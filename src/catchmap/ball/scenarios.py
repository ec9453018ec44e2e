"""Seeded throw families (the paper's and beyond), aimed with drag at the catching surface or,
``thrower``, at a box of space in front of the arm."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from catchmap.ball.flight import (
    crossing_of_plane_x,
    first_crossing_x,
    fly_many,
    integrate_flight,
)
from catchmap.ball.params import DEFAULT_BALL, BallParams, varied
from catchmap.ball.throw import Deflection, Gust, Throw
from catchmap.errors import InvalidParameter, UnreachableThrow


@dataclass(frozen=True)
class Scenario:
    """A family of seeded throws; the default is the paper's (DESIGN §2): a person throws
    from about 3 m at 8-10 m/s.

    Release points and speeds are drawn uniformly from the ranges below; each throw is
    aimed, with the nominal ball's drag, at a point of the catching surface: the catch point
    l(q) with the elbow at ``q_alpha``, J3 at 0 and J1, J2 drawn from their ranges; or,
    where ``aim_box`` is set, at a point drawn in that box (``aim_q1``, ``aim_q2`` and
    ``q_alpha`` then unused). The real ball then differs from the nominal one and may be
    disturbed; the simulation flies what really happens.

    Attributes:
        name: the family's name.
        release_x, release_y, release_z: ranges of the release point in [m].
        speed: range of the release speed in [m/s].
        aim_q1, aim_q2: ranges of J1, J2 of the aim point on the catching surface [rad].
        q_alpha: elbow (J4) angle of the catching surface in [rad].
        aim_box: ((x lo, x hi), (y lo, y hi), (z lo, z hi)) [m]: aim points drawn
            uniformly in this box of space instead of on the catching surface (a thrower
            who aims at the space in front of the arm, not at any controller's surface;
            some of its points the arm cannot reach); None: on the surface. A release
            speed too low to reach its aim point is raised to 1.05× the least that reaches
            it without drag.
        high_arc: aim on the high arc (a lob) rather than the low one.
        mismatch: the real ball's spread about the nominal one, as fractions: (drag
            coefficient, mass, radius), each drawn uniformly in ±spread.
        spin_rps: range of the spin's magnitude [rev/s], about a uniformly random axis.
        lift_coefficient: the Magnus lift per spin ratio of a spinning ball [-].
        gust_accel: range of a gust's acceleration [m/s²] (horizontal, random direction);
            (0, 0): no gust. gust_duration_s: range of its duration [s].
        deflect_deg: range of the deflection angle [deg]; (0, 0): none. Gusts start and
            deflections happen at a random moment between 30% and 70% of the time to the
            aim point.
        visible_within_m: range of the distance to the shoulder at which the ball is first
            seen [m] (the throw starts there, mid-flight); None: from the release.
        rate_hz: sample rate of the generated throw in [Hz].
        x_end: the flight is sampled until the ball passes behind x = x_end [m]
            or reaches the floor.
        stray: off-nominal throws instead (:func:`stray_throws`: wide misses, behind and
            past the base, straight up in front, at the pedestal, from behind), which the
            arm need not catch but must survive within its limits; the ranges are unused.
    """

    name: str = "paper"
    release_x: tuple[float, float] = (2.8, 3.2)
    release_y: tuple[float, float] = (-0.3, 0.3)
    release_z: tuple[float, float] = (1.4, 1.8)
    speed: tuple[float, float] = (8.0, 10.0)
    aim_q1: tuple[float, float] = (-0.4, 0.4)
    aim_q2: tuple[float, float] = (0.1, 0.9)
    q_alpha: float = np.pi / 2
    high_arc: bool = False
    mismatch: tuple[float, float, float] = (0.2, 0.1, 0.05)
    spin_rps: tuple[float, float] = (0.0, 0.0)
    lift_coefficient: float = 1.0
    gust_accel: tuple[float, float] = (0.0, 0.0)
    gust_duration_s: tuple[float, float] = (0.05, 0.2)
    deflect_deg: tuple[float, float] = (0.0, 0.0)
    visible_within_m: tuple[float, float] | None = None
    rate_hz: float = 1000.0
    x_end: float = -0.5
    stray: bool = False
    aim_box: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] | None = None

    def __post_init__(self) -> None:
        ranges = ("release_x", "release_y", "release_z", "speed", "aim_q1", "aim_q2")
        ranges += ("spin_rps", "gust_accel", "gust_duration_s", "deflect_deg")
        for name in ranges + (("visible_within_m",) if self.visible_within_m else ()):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise InvalidParameter(f"scenario range {name} must have low <= high")
        if self.aim_box is not None:
            object.__setattr__(self, "aim_box", _box(self.aim_box, self.release_x[0]))
        if self.speed[0] <= 0 or self.rate_hz <= 0:
            raise InvalidParameter("scenario speed and rate must be positive")
        if not all(0 <= m < 1 for m in self.mismatch):
            raise InvalidParameter("scenario mismatch spreads must lie in [0, 1)")


def _box(box, release_x: float) -> tuple:
    """``box`` as three (low, high) ranges of floats, each finite with low <= high, its x
    below ``release_x`` (the aim ahead of the release)."""
    try:
        ranges = tuple((float(lo), float(hi)) for lo, hi in box)
    except (TypeError, ValueError):
        ranges = ()
    finite = all(math.isfinite(x) for pair in ranges for x in pair)
    if len(ranges) != 3 or not finite or not all(lo <= hi for lo, hi in ranges):
        raise InvalidParameter(
            f"scenario aim_box must be three finite ranges (x, y, z) [m], low <= high; got {box!r}"
        )
    if ranges[0][1] >= release_x:
        raise InvalidParameter("scenario aim_box must lie ahead of the release (x below release_x)")
    return ranges


# The families of `catchmap eval --scenario NAME` (docs/world.md, "Flight families").
SCENARIOS: dict[str, Scenario] = {
    "paper": Scenario(),
    "wide": Scenario(
        name="wide",
        release_x=(2.5, 3.5),
        release_y=(-0.6, 0.6),
        release_z=(1.2, 2.0),
        speed=(7.0, 12.0),
        aim_q1=(-0.6, 0.6),
        aim_q2=(0.0, 1.0),
    ),
    "spin": Scenario(name="spin", spin_rps=(0.0, 20.0)),
    "gust": Scenario(name="gust", gust_accel=(1.0, 5.0)),
    "deflect": Scenario(name="deflect", deflect_deg=(3.0, 10.0)),
    "late": Scenario(name="late", visible_within_m=(1.0, 1.6)),
    "lob": Scenario(
        name="lob",
        release_x=(1.4, 2.2),
        release_y=(-0.3, 0.3),
        release_z=(1.0, 1.6),
        speed=(2.5, 5.0),
        high_arc=True,
    ),
    "stray": Scenario(name="stray", stray=True),
    # Aimed at a box of space in front of the arm, not at its catching surface: from the
    # shoulder (0, 0, 0.846 m), x 0-1.2 m ahead, 0.9 m to either side, 0.45 m below it to
    # 0.85 m above; the arm reaches 0.96 m from the shoulder (ElbowReach.r_max), so about
    # half of the box (46% of its volume) is out of its reach.
    "thrower": Scenario(
        name="thrower",
        release_x=(2.5, 3.5),
        release_y=(-0.6, 0.6),
        release_z=(1.2, 2.0),
        speed=(6.0, 12.0),
        aim_box=((0.0, 1.2), (-0.9, 0.9), (0.4, 1.7)),
    ),
}
DEFAULT_SCENARIO = SCENARIOS["paper"]

MAX_SEED = 2**63 - 1
"""Largest seed of generated throws (NumPy takes any; files and flags bound it here)."""


def get_scenario(name: str) -> Scenario:
    """The family called ``name``; an unknown name is an :class:`InvalidParameter`."""
    try:
        return SCENARIOS[name]
    except KeyError:
        known = ", ".join(SCENARIOS)
        raise InvalidParameter(f"unknown scenario {name!r}; choose one of: {known}") from None


def aim_velocity(
    p_release: np.ndarray,
    p_aim: np.ndarray,
    speed: np.ndarray,
    ball: BallParams = DEFAULT_BALL,
    tol_m: float = 1e-9,
    high_arc: bool = False,
) -> np.ndarray:
    """Release velocities that carry balls through aim points, drag included (the low arc,
    or with ``high_arc`` the high one, a lob).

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
    root = np.sqrt(disc) if high_arc else -np.sqrt(disc)
    elevation = np.arctan((v**2 + root) / (g * horizontal))
    theta = np.stack([np.arctan2(d[:, 1], d[:, 0]), elevation], axis=1)
    duration = 1.5 * float(np.max(horizontal / (v * np.cos(elevation)))) + 0.1

    def residual(angles: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Where ``rows``' flights at ``angles`` cross their aim planes, less the aim points."""
        az, el = angles[..., 0], angles[..., 1]
        vel = v[rows][..., None] * np.stack(
            [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1
        )
        b = angles.shape[:-1]
        start = np.broadcast_to(p0[rows], (*b, 3))
        x_plane = np.broadcast_to(pa[rows, 0], b).reshape(-1)
        _, points = first_crossing_x(
            start.reshape(-1, 3), vel.reshape(-1, 3), duration, x_plane, ball=ball
        )
        target = np.broadcast_to(pa[rows, 1:], (*b, 2)).reshape(-1, 2)
        return (points[:, 1:] - target).reshape(*b, 2)

    # Each throw's Newton steps stop where its own residual is below tol_m, so that its
    # aim does not depend on the other throws of the batch.
    eps, rows = 1e-6, np.arange(len(theta))
    for _ in range(12):
        # Evaluate the points and their two finite-difference neighbours in one batch.
        here = theta[rows]
        r = residual(np.stack([here, here + [eps, 0.0], here + [0.0, eps]]), rows)
        moving = ~np.all(np.abs(r[0]) < tol_m, axis=-1)
        rows, here, r = rows[moving], here[moving], r[:, moving]
        if not len(rows):
            break
        jac = np.stack([(r[1] - r[0]) / eps, (r[2] - r[0]) / eps], axis=-1)
        theta[rows] = here - np.linalg.solve(jac, r[0][..., None])[..., 0]
    else:
        r0 = residual(theta[None], np.arange(len(theta)))[0]
        if not np.all(np.abs(r0) < 1e3 * tol_m):
            raise UnreachableThrow("aiming a throw did not converge; check the scenario ranges")
    az, el = theta[:, 0], theta[:, 1]
    return v[:, None] * np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], 1)


def catch_surface_point(robot, q1: np.ndarray, q2: np.ndarray, q_alpha: float) -> np.ndarray:
    """Catch points l(q1, q2, 0, q_alpha) of the catching surface in [m], shape (b, 3)."""
    return np.array(
        [robot.catch_position(np.array([a, b, 0.0, q_alpha])) for a, b in zip(q1, q2, strict=True)]
    )


def min_speed(p_release: np.ndarray, p_aim: np.ndarray, gravity: float) -> np.ndarray:
    """The least release speed that reaches each aim point without drag [m/s], shape (b,)."""
    d = p_aim - p_release
    horizontal, dz = np.hypot(d[:, 0], d[:, 1]), d[:, 2]
    return np.sqrt(gravity * (dz + np.hypot(dz, horizontal)))


def _span(bounds, u):
    return bounds[0] + (bounds[1] - bounds[0]) * u


def _unit(u1, u2) -> np.ndarray:
    """A direction uniformly distributed on the sphere, from two uniform draws."""
    z, phi = 2.0 * u1 - 1.0, 2.0 * np.pi * u2
    r = np.sqrt(1.0 - z * z)
    return np.array([r * np.cos(phi), r * np.sin(phi), z])


def _real_ball(sc: Scenario, ball: BallParams, u: np.ndarray) -> BallParams:
    """The real ball of one throw: the nominal one varied, spinning in the spin family."""
    factors = [1.0 + m * (2.0 * x - 1.0) for m, x in zip(sc.mismatch, u[:3], strict=True)]
    real = varied(ball, *factors)
    spin = _span(sc.spin_rps, u[3]) * 2.0 * np.pi
    if spin > 0:
        real = replace(real, lift_coefficient=sc.lift_coefficient)
        real = replace(real, spin=tuple(float(w) for w in spin * _unit(u[4], u[5])))
    return real


def _disturbances(sc: Scenario, u: np.ndarray, t_release, t_aim, v_at):
    """The gust and the deflection of one throw (None where the family has none)."""
    t_event = t_release + (0.3 + 0.4 * u[6]) * (t_aim - t_release)
    t_event = t_release + round((t_event - t_release) * sc.rate_hz) / sc.rate_hz
    gust = deflection = None
    if sc.gust_accel[1] > 0:
        heading = 2.0 * np.pi * u[7]
        accel = _span(sc.gust_accel, u[8]) * np.array([np.cos(heading), np.sin(heading), 0.0])
        duration = round(_span(sc.gust_duration_s, u[9]) * sc.rate_hz) / sc.rate_hz
        gust = Gust(float(t_event), float(duration), tuple(float(a) for a in accel))
    if sc.deflect_deg[1] > 0:
        v = v_at(t_event)
        axis = np.cross(v, _unit(u[10], u[11]))
        angle = np.radians(_span(sc.deflect_deg, u[8]))
        deflection = Deflection.about(float(t_event), axis, float(angle))
    return gust, deflection


def generate_throws(
    n: int,
    seed: int = 0,
    scenario: Scenario | str = DEFAULT_SCENARIO,
    ball: BallParams = DEFAULT_BALL,
    robot=None,
) -> list[Throw]:
    """Seeded throws of a family (default: the paper's), sampled at ``rate_hz``.

    Throw ``k`` of seed ``s`` depends only on (s, k) and the family: the first throws of a
    larger set are the same throws. Each flies its real ball and disturbances (see
    :class:`Scenario`); its samples are that true flight.
    """
    if n < 1:
        raise InvalidParameter(f"number of throws must be at least 1, got {n}")
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if sc.stray:
        return stray_throws(n, seed, ball)
    if robot is None:
        from catchmap.arm.robot import Robot

        robot = Robot()
    rngs = [np.random.default_rng([seed, k]) for k in range(n)]
    draws = np.array([r.random(6) for r in rngs])
    extra = np.array([r.random(12) for r in rngs])
    more = np.array([r.random() for r in rngs])  # drawn last: the other draws unchanged
    p_release = np.stack(
        [_span(sc.release_x, draws[:, 0]), _span(sc.release_y, draws[:, 1])]
        + [_span(sc.release_z, draws[:, 2])],
        axis=1,
    )
    speed = _span(sc.speed, draws[:, 3])
    p_aim = _aim_points(sc, robot, draws[:, 4], draws[:, 5], more)
    if sc.high_arc or sc.aim_box is not None:
        speed = np.maximum(speed, 1.05 * min_speed(p_release, p_aim, ball.gravity))
    v_release = aim_velocity(p_release, p_aim, speed, ball, high_arc=sc.high_arc)
    dt = 1.0 / sc.rate_hz
    # Slower than half its horizontal release speed the ball would be long on the floor; a
    # lob is there sooner (drag-free time to the floor, with a margin).
    vz, g = v_release[:, 2], ball.gravity
    to_floor = 1.3 * (vz + np.sqrt(vz**2 + 2 * g * p_release[:, 2])) / g
    to_end = (p_release[:, 0] - sc.x_end) / (0.5 * np.hypot(*v_release.T[:2]))
    duration = float(np.max(np.minimum(to_end, to_floor)))
    t, ps, vs = integrate_flight(p_release, v_release, duration, dt, ball=ball)
    t_aim, _ = crossing_of_plane_x(t, ps, vs, p_aim[:, 0])
    t_aim = np.where(np.isfinite(t_aim), t_aim, 0.5 * duration)
    plans = [
        _plan(sc, ball, extra[k], (p_release[k], v_release[k]), p_aim[k], t_aim[k], vs[:, k], dt)
        for k in range(n)
    ]
    return _sampled(sc, seed, plans, extra, duration, dt, robot.shoulder_position())


def _aim_points(sc: Scenario, robot, u1, u2, u3) -> np.ndarray:
    """The aim points [m], shape (b, 3): in the family's box, or on the catching surface
    (J1, J2 from ``u1``, ``u2``; ``u3`` unused there)."""
    if sc.aim_box is None:
        return catch_surface_point(robot, _span(sc.aim_q1, u1), _span(sc.aim_q2, u2), sc.q_alpha)
    (x, y, z) = sc.aim_box
    return np.stack([_span(x, u1), _span(y, u2), _span(z, u3)], axis=1)


def _plan(sc, ball, u, release, p_aim, t_aim, v_nominal, dt) -> Throw:
    """One throw before it is flown: release state (p [m], v [m/s]), real ball and
    disturbances (timed on the nominal flight ``v_nominal``, sampled every ``dt``)."""
    real = _real_ball(sc, ball, u)
    gust, deflection = _disturbances(sc, u, 0.0, t_aim, lambda te: v_nominal[round(te / dt)])
    return Throw([0.0], release[0], "", p_aim, release[1], real, gust, deflection)


def _sampled(sc, seed, plans, extra, duration, dt, shoulder) -> list[Throw]:
    """The planned throws flown (true dynamics) and sampled, cut where the family says."""
    t, ps, vs, _ = fly_many(plans, duration, dt)
    throws = []
    for k, plan in enumerate(plans):
        gone = (ps[:, k, 0] < sc.x_end) | (ps[:, k, 2] < plan.ball.radius)
        end = int(np.argmax(gone)) if gone.any() else len(t)
        start = 0
        if sc.visible_within_m is not None:
            near = np.linalg.norm(ps[:end, k] - shoulder, axis=1)
            seen = near <= _span(sc.visible_within_m, extra[k][6])
            start = int(np.argmax(seen)) if seen.any() else 0
        name = f"seed{seed}-{k:04d}" if sc.name == "paper" else f"{sc.name}-seed{seed}-{k:04d}"
        t_start = float(t[start])
        throws.append(
            Throw(
                t[start:end],
                ps[start:end, k],
                name=name,
                p_aim=plan.p_aim,
                v_release=vs[start, k],
                ball=plan.ball,
                gust=plan.gust if plan.gust and plan.gust.t_s >= t_start else None,
                deflection=plan.deflection
                if plan.deflection and plan.deflection.t_s >= t_start
                else None,
                family=sc.name,
            )
        )
    return throws


# Off-nominal throws (``stray``): where no catch is expected but the arm must stay safe.
# Each kind: release box, target box [m] ((lo, hi) per axis; the target's y of the
# ``_MIRROR_Y`` kinds takes either sign), and the speed range [m/s] the ball covers the
# straight line with.
STRAY_KINDS: dict[str, dict] = {
    "wide miss": dict(
        release=((2.5, 3.5), (-0.6, 0.6), (1.2, 2.0)),
        target=((-0.3, 0.5), (1.0, 1.6), (0.5, 2.2)),
        speed=(6.0, 11.0),
    ),
    "behind the base": dict(
        release=((2.8, 3.2), (-0.3, 0.3), (1.4, 1.8)),
        target=((-0.6, -0.3), (-0.4, 0.4), (0.6, 1.8)),
        speed=(7.0, 11.0),
    ),
    "sideways past the base": dict(
        release=((2.8, 3.2), (-0.3, 0.3), (1.2, 1.8)),
        target=((-0.2, 0.3), (0.4, 0.8), (0.3, 1.2)),
        speed=(7.0, 11.0),
    ),
    "straight up in front": dict(
        release=((0.6, 1.2), (-0.3, 0.3), (0.8, 1.2)),
        target=((0.5, 1.3), (-0.4, 0.4), (2.2, 2.8)),
        speed=(5.0, 7.0),
    ),
    "at the pedestal": dict(
        release=((2.8, 3.2), (-0.3, 0.3), (1.2, 1.8)),
        target=((-0.1, 0.2), (-0.2, 0.2), (0.05, 0.5)),
        speed=(7.0, 11.0),
    ),
    "from behind": dict(
        release=((-3.2, -2.8), (-0.3, 0.3), (1.4, 1.8)),
        target=((0.0, 0.5), (-0.3, 0.3), (0.8, 1.4)),
        speed=(7.0, 10.0),
    ),
}
_MIRROR_Y = ("wide miss", "sideways past the base")


def stray_throws(n: int, seed: int = 0, ball: BallParams = DEFAULT_BALL) -> list[Throw]:
    """Off-nominal throws, the kinds of :data:`STRAY_KINDS` in turn (throw k is of kind
    k mod 6): each released in its box and sent, drag-free, through a point of its target
    box at its speed, then flown with its real ball; sampled at 1 kHz until it reaches the
    floor or leaves a 4 m box about the arm (at most 2 s). Throw k depends only on (seed, k).
    """
    if n < 1:
        raise InvalidParameter(f"number of throws must be at least 1, got {n}")
    sc, kinds, plans = SCENARIOS["stray"], list(STRAY_KINDS), []
    for k in range(n):
        u = np.random.default_rng([seed, k, 7]).random(20)
        kind = kinds[k % len(kinds)]
        box = STRAY_KINDS[kind]
        p0 = np.array([_span(b, x) for b, x in zip(box["release"], u[:3], strict=True)])
        target = np.array([_span(b, x) for b, x in zip(box["target"], u[3:6], strict=True)])
        if kind in _MIRROR_Y and u[6] < 0.5:
            target[1] = -target[1]
        duration = np.linalg.norm(target - p0) / _span(box["speed"], u[7])
        v0 = (target - p0) / duration + 0.5 * duration * np.array([0.0, 0.0, ball.gravity])
        plans.append(Throw([0.0], p0, "", target, v0, _real_ball(sc, ball, u[8:14])))
    dt = 1.0 / sc.rate_hz
    t, ps, _, _ = fly_many(plans, 2.0, dt)
    throws = []
    for k, plan in enumerate(plans):
        gone = (ps[:, k, 2] < plan.ball.radius) | np.any(np.abs(ps[:, k, :2]) > 4.0, axis=1)
        end = int(np.argmax(gone)) if gone.any() else len(t)
        end = max(end, 2)
        kind = kinds[k % len(kinds)].replace(" ", "-")
        name = f"stray-{kind}-seed{seed}-{k:04d}"
        throws.append(
            Throw(
                t[:end],
                ps[:end, k],
                name=name,
                p_aim=plan.p_aim,
                v_release=plan.v_release,
                ball=plan.ball,
                family="stray",
            )
        )
    return throws
