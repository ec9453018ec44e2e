"""The fast forms of the closed loop's arithmetic compute the same numbers, bit for bit, as
the plain array forms they replace (a restructuring changes no result)."""

import numpy as np
import pytest
from scipy import ndimage

from catchmap.ball.flight import acceleration, integrate_flight
from catchmap.ball.params import DEFAULT_BALL, varied
from catchmap.ball.scenarios import generate_throws
from catchmap.evaluation.episode import build_rig, run_throw, simulate
from catchmap.evaluation.record import Log
from catchmap.perception.detector import find_blobs
from catchmap.perception.image import Frame

BALLS = [DEFAULT_BALL, varied(DEFAULT_BALL, 1.3, 0.9, 1.1, spin=(3.0, -20.0, 7.0))]


@pytest.mark.parametrize("ball", BALLS)
def test_one_ball_flight_is_the_batched_flight_bit_for_bit(ball):
    rng = np.random.default_rng(0)
    for trial in range(200):
        p, v = rng.normal(0, 2, 3), rng.normal(0, 8, 3) * np.exp(rng.normal(0, 1))
        extra = rng.normal(0, 3, 3) if trial % 2 else None
        batched_extra = None if extra is None else extra[None]
        a_one = acceleration(v, ball, extra)
        np.testing.assert_array_equal(a_one, acceleration(v[None], ball, batched_extra)[0])
        dt, substeps = float(rng.uniform(1e-4, 5e-3)), int(rng.integers(1, 5))
        one = integrate_flight(p, v, 4 * dt, dt, substeps, ball, extra)
        batch = integrate_flight(p[None], v[None], 4 * dt, dt, substeps, ball, batched_extra)
        np.testing.assert_array_equal(one[1], batch[1][:, 0])
        np.testing.assert_array_equal(one[2], batch[2][:, 0])


def _disc_reference(image, u0, v0, u, v, rho, s, weight):
    """One disc's supersampled coverage over its own box, as first written."""
    rows, cols = image.shape
    a0, b0 = max(int(np.floor(u - rho)) - 1, u0), max(int(np.floor(v - rho)) - 1, v0)
    a1, b1 = min(int(np.ceil(u + rho)) + 1, u0 + cols), min(int(np.ceil(v + rho)) + 1, v0 + rows)
    if a1 <= a0 or b1 <= b0:
        return
    offsets = (np.arange(s) + 0.5) / s
    us = a0 + (np.arange(a1 - a0)[:, None] + offsets[None, :]).ravel()
    vs = b0 + (np.arange(b1 - b0)[:, None] + offsets[None, :]).ravel()
    inside = ((us[None, :] - u) ** 2 + (vs[:, None] - v) ** 2) <= rho**2
    cover = inside.reshape(b1 - b0, s, a1 - a0, s).mean(axis=(1, 3))
    image[b0 - v0 : b1 - v0, a0 - u0 : a1 - u0] += weight * cover


def test_frame_pixels_are_the_disc_by_disc_raster():
    rng = np.random.default_rng(1)
    for trial in range(300):
        s, k = int(rng.integers(1, 6)), int(rng.integers(1, 4))
        w, h = (int(x) for x in rng.integers(1, 30, 2))
        u0, v0 = int(rng.integers(1 - w, 120)), int(rng.integers(1 - h, 120))  # overlaps
        c = rng.uniform(-5, 135, 2)
        discs = [
            (
                float(c[0] + rng.normal(0, 0.7)),
                float(c[1] + rng.normal(0, 0.7)),
                rng.uniform(0.2, 6),
            )
            for _ in range(k)
        ]
        back = rng.uniform(0, 0.3, (128, 128)) if trial % 2 else None
        frame = Frame(128, 128, discs, back, 0.0, None, s)
        expected = np.zeros((128, 128)) if back is None else back.copy()
        for u, v, rho in discs:
            _disc_reference(expected, 0, 0, u, v, rho, s, 1.0 / k)
        window = expected[max(v0, 0) : v0 + h, max(u0, 0) : u0 + w]
        np.testing.assert_array_equal(frame.pixels(u0, v0, u0 + w, v0 + h), window)


def test_blob_moments_are_the_whole_image_moments():
    rng = np.random.default_rng(2)
    for _ in range(300):
        image = rng.normal(0.3, 0.25, tuple(int(x) for x in rng.integers(1, 40, 2)))
        origin = (int(rng.integers(0, 100)), int(rng.integers(0, 100)))
        mask = image > 0.5
        blobs = find_blobs(image, 0.5, origin)
        labels, n = ndimage.label(mask)
        assert len(blobs) == n
        if not n:
            continue
        weights, (rows, cols) = np.where(mask, image, 0.0), np.indices(image.shape)
        index = np.arange(1, n + 1)
        m00 = ndimage.sum(weights, labels, index)
        mu = ndimage.sum(weights * (cols + 0.5), labels, index) / m00 + origin[0]
        mv = ndimage.sum(weights * (rows + 0.5), labels, index) / m00 + origin[1]
        area = ndimage.sum(mask, labels, index)
        for k, blob in enumerate(blobs):
            np.testing.assert_array_equal(blob.uv, [mu[k], mv[k]])
            assert blob.area == int(area[k])


def test_monitor_summaries_come_from_the_logged_steps():
    rig = build_rig()
    throw = generate_throws(1, seed=3)[0]
    log, trace = Log(), []
    monitor = simulate(rig, throw, log=log, trace=trace)
    tau, q = np.array(log.tau), np.array(log.q)
    assert monitor.steps == len(trace) == len(log.t_s) > 100
    np.testing.assert_array_equal(monitor.peak_tau, np.max(np.abs(tau), axis=0) / rig.robot.tau_max)
    margin = min(np.min(q - rig.robot.q_min), np.min(rig.robot.q_max - q))
    assert monitor.margin == margin
    track = [k for k, phase in enumerate(log.phase) if phase == "track"]
    tracking = np.max(np.abs(np.array(log.q_des)[track] - q[track]))
    assert len(monitor.cost_terms) == len(track) > 0 and monitor.tracking == tracking
    assert run_throw(throw, rig).sim_steps == monitor.steps


def test_one_generated_throw_flies_as_the_batch():
    from catchmap.ball.flight import fly, fly_many
    from catchmap.ball.scenarios import SCENARIOS

    for family in ("paper", "deflect", "gust", "spin", "lob"):
        for throw in generate_throws(3, seed=17, scenario=SCENARIOS[family]):
            duration = float(throw.t_s[-1] - throw.t_s[0])
            one = fly(throw, duration)
            _, p, v, a = fly_many([throw], duration)
            for ours, batched in ((one.p, p), (one.v, v), (one.a, a)):
                np.testing.assert_array_equal(ours, batched[:, 0])  # one integrator


def test_the_float_forms_of_the_cycle_are_the_array_forms():
    from catchmap.control.guard import _bounded
    from catchmap.control.limits import LimitShield, braking_deceleration
    from catchmap.control.servo import Reference

    rig = build_rig()
    robot = rig.robot
    shield = LimitShield(robot, braking_deceleration(robot, 0.8), 1e-3)
    rng = np.random.default_rng(4)
    odd = (np.nan, np.inf, -np.inf, 0.0, -0.0)
    for trial in range(2000):
        x = rng.normal(0, 3, 4)
        if trial % 5 == 0:
            x[rng.integers(4)] = odd[trial % len(odd)]
        bounded = _bounded(x, 4, 2.5)
        expected = np.abs(x).max() <= 2.5
        assert (bounded is not None) == bool(expected) and (bounded is None or bounded is x)
        ref = Reference(robot.q_min + rng.uniform(-0.1, 1.1, 4) * (robot.q_max - robot.q_min), x, x)
        shield.reset()
        passes = shield._passes(ref, ref.q, np.zeros(4))
        safe = shield.safe(ref.q, ref.qd).all() and (np.abs(ref.qd) <= robot.qd_max).all()
        arm = (shield.arm_decel, shield.arm_low, shield.arm_high)
        assert passes == bool(safe and shield.safe(ref.q, np.zeros(4), *arm).all())


class _Counting:
    """A sensor that counts its calls."""

    def __init__(self, sensor) -> None:
        self.sensor, self.calls = sensor, 0

    def reset(self, seed=None) -> None:
        self.sensor.reset(seed=seed)

    def __call__(self, time_s):
        self.calls += 1
        return self.sensor(time_s)


class _Blind:
    """A controller without ``watching``: it is given the ball on every cycle."""

    def __init__(self, controller) -> None:
        self.controller = controller

    def reset(self) -> None:
        self.controller.reset()

    def step(self, time_s, ball, joints):
        return self.controller.step(time_s, ball, joints)


@pytest.mark.parametrize(("family", "vision"), [("paper", "stereo"), ("late", "stereo")])
def test_no_frames_after_the_controller_stops_watching_and_the_same_record(family, vision):
    import json
    from dataclasses import asdict

    throw = generate_throws(1, seed=8, scenario=family)[0]
    records, calls = [], []
    for wrap in (False, True):
        rig = build_rig(vision=vision)
        if wrap:
            rig.controller = _Blind(rig.controller)
        rig.sensor = _Counting(rig.sensor)
        records.append(json.dumps(asdict(run_throw(throw, rig))))  # NaN equal to NaN
        calls.append(rig.sensor.calls)
        controller = rig.controller.controller if wrap else rig.controller
        assert not controller.watching  # caught, declined or dropped: it moved on its own
    assert records[0] == records[1]
    assert calls[1] == json.loads(records[1])["sim_steps"] > calls[0] > 0


def test_the_streamed_crossing_is_the_stored_flights_crossing_bit_for_bit():
    from catchmap.ball.flight import crossing_of_plane_x, first_crossing_x, integrate_flight

    rng = np.random.default_rng(9)
    for k, ball in enumerate(BALLS * 2):
        b = 150
        p0 = np.column_stack([rng.uniform(2, 4, b), rng.uniform(-1, 1, b), rng.uniform(0.5, 2, b)])
        v0 = np.column_stack([rng.uniform(-12, 2, b), rng.uniform(-2, 2, b), rng.uniform(-1, 5, b)])
        x_plane = rng.uniform(-0.5, 3.0, b)  # some never reached, some behind the start
        duration = 0.3 + 0.2 * k
        stored = crossing_of_plane_x(*integrate_flight(p0, v0, duration, ball=ball), x_plane)
        streamed = first_crossing_x(p0, v0, duration, x_plane, ball=ball)
        crossed = np.isfinite(stored[0])
        assert 0 < crossed.sum() < b
        for ours, theirs in zip(streamed, stored, strict=True):
            np.testing.assert_array_equal(ours, theirs)


def test_the_batched_acceleration_sums_the_speed_as_the_norm_does():
    rng = np.random.default_rng(4)
    for shape in ((5000, 3), (40, 30, 3)):
        for scale in (1e-3, 1.0, 30.0):
            v = rng.normal(0.0, scale, shape)
            a = acceleration(v, DEFAULT_BALL)
            expected = -DEFAULT_BALL.drag_per_speed2 * np.linalg.norm(v, axis=-1, keepdims=True) * v
            expected[..., 2] -= DEFAULT_BALL.gravity
            np.testing.assert_array_equal(a, expected)
