"""Cameras, centroids, triangulation and the ball estimator."""

from dataclasses import replace

import numpy as np
import pytest

from catchmap.ball.flight import flight_states
from catchmap.ball.scenarios import SCENARIOS, generate_throws
from catchmap.perception.estimator import BallEstimator, EstimatorConfig
from catchmap.perception.stereo import StereoVision, VisionConfig
from catchmap.perception.triangulation import triangulate
from catchmap.sim.simulation import Simulation


@pytest.fixture(scope="module")
def sim():
    return Simulation()


@pytest.fixture(scope="module")
def cameras(sim):
    sim.reset()
    return StereoVision(sim).cameras


def test_noise_free_triangulation_recovers_points(cameras):
    rng = np.random.default_rng(0)
    for _ in range(50):
        p = rng.uniform([0.3, -0.5, 0.8], [3.0, 0.5, 1.9])
        uvs = [cam.project(p)[0] for cam in cameras]
        point, rms = triangulate(cameras, uvs)
        assert np.linalg.norm(point - p) <= 1e-9
        assert rms < 1e-6


def test_projection_and_back_projection_agree(cameras):
    rng = np.random.default_rng(1)
    for cam in cameras:
        for _ in range(20):
            p = rng.uniform([0.3, -0.5, 0.8], [3.0, 0.5, 1.9])
            uv, depth = cam.project(p)
            assert depth > 0
            ray = cam.ray(uv)
            # The ray from the camera centre through the pixel passes through the point.
            along = (p - cam.c) @ ray
            assert np.linalg.norm(cam.c + along * ray - p) <= 1e-9


def test_both_cameras_see_the_flight(sim):
    vision = StereoVision(sim, VisionConfig(pixel_noise=0.0))
    throw = generate_throws(1, seed=0)[0]
    seen = 0
    for p in throw.p_world[::20]:
        sim.data.qpos[sim.index.ball_qpos : sim.index.ball_qpos + 3] = p
        sim.data.time = 0.0
        import mujoco

        mujoco.mj_forward(sim.model, sim.data)
        seen += all(vision.centroid(k) is not None for k in range(2))
    assert seen >= 0.8 * len(throw.p_world[::20])


def test_fast_and_rendered_centroids_agree(sim):
    """On the same frames, the rasterized disc and MuJoCo's rendering agree within 0.5 px."""
    import mujoco

    fast = StereoVision(sim, VisionConfig(pixel_noise=0.0))
    rendered = StereoVision(sim, mode="rendered")
    throw = generate_throws(1, seed=3)[0]
    gaps = []
    for p in throw.p_world[20:260:24]:
        sim.reset()
        sim.data.qpos[sim.index.ball_qpos : sim.index.ball_qpos + 3] = p
        mujoco.mj_forward(sim.model, sim.data)
        for k in range(2):
            a, b = fast.centroid(k), rendered.centroid(k)
            if a is not None and b is not None:
                gaps.append(np.linalg.norm(a - b))
    rendered.close()
    assert len(gaps) >= 10
    assert max(gaps) < 0.5


def _feed(estimator, states, every=1, lose=(), noise=0.0, rng=None):
    errors = []
    for k in range(0, len(states.t_s), every):
        p = states.p[k] + (rng.normal(0, noise, 3) if noise else 0.0)
        estimator.update(states.t_s[k], None if k in lose else p)
        est = estimator.state_at(states.t_s[k])
        errors.append(
            (np.linalg.norm(est.p - states.p[k]), np.linalg.norm(est.v - states.v[k]))
            if est.valid
            else (np.nan, np.nan)
        )
    return np.array(errors)


def test_estimator_converges_on_a_noise_free_throw():
    # The estimator's own model: a ball exactly as nominal.
    exact = replace(SCENARIOS["paper"], mismatch=(0.0, 0.0, 0.0))
    states = flight_states(generate_throws(1, seed=4, scenario=exact)[0])
    estimator = BallEstimator(EstimatorConfig(meas_sigma_m=1e-4, accel_sigma=0.01))
    errors = _feed(estimator, states)
    assert estimator.confirmed and estimator.t_confirmed < 0.05
    assert errors[-1, 0] < 1e-4 and errors[-1, 1] < 1e-2


def test_estimator_bridges_twenty_lost_frames_and_recovers():
    states = flight_states(generate_throws(1, seed=5)[0])
    rng = np.random.default_rng(0)
    gap = set(range(150, 170))
    estimator = BallEstimator()
    errors = _feed(estimator, states, lose=gap, noise=0.003, rng=rng)
    assert estimator.confirmed
    during = errors[150:170]
    assert np.all(np.isfinite(during[:, 0])), "it keeps predicting through the gap"
    assert np.max(during[:, 0]) < 0.01
    assert errors[-1, 0] < 0.005 and errors[-1, 1] < 0.15


def test_bad_measurements_are_rejected_without_crashing():
    states = flight_states(generate_throws(1, seed=6)[0])
    estimator = BallEstimator()
    _feed(
        estimator,
        states.__class__(states.t_s[:100], states.p[:100], states.v[:100], states.a[:100]),
    )
    before = estimator.state_at(states.t_s[100])
    assert not estimator.update(states.t_s[100], np.array([np.nan, 0.0, 1.0]))
    assert not estimator.update(states.t_s[101], np.array([np.inf, 0.0, 1.0]))
    assert not estimator.update(states.t_s[102], states.p[102] + [1.0, 0.0, 0.0])  # outlier
    assert estimator.rejected >= 1
    after = estimator.state_at(states.t_s[102])
    assert after.valid and np.linalg.norm(after.p - states.p[102]) < 0.01
    assert np.linalg.norm(before.p - states.p[100]) < 0.01


def test_a_ball_out_of_the_image_gives_no_centroid(sim):
    import mujoco

    vision = StereoVision(sim)
    sim.reset()
    sim.data.qpos[sim.index.ball_qpos : sim.index.ball_qpos + 3] = (1.6, 0.0, 6.0)  # far above
    mujoco.mj_forward(sim.model, sim.data)
    assert vision.centroid(0) is None and vision.centroid(1) is None
    vision.reset()
    assert vision.update(0.0) == []  # delivered only after the latency
    (measurement,) = vision.update(0.002)
    assert measurement.p is None


def test_the_arm_occludes_the_ball(sim):
    import mujoco

    vision = StereoVision(sim, VisionConfig(pixel_noise=0.0))
    sim.reset()
    mujoco.mj_forward(sim.model, sim.data)
    cam = vision.cameras[0]
    palm = sim.data.geom_xpos[sim.model.body("palm").geomadr[0]].copy()
    away = (palm - cam.c) / np.linalg.norm(palm - cam.c)
    sim.data.qpos[sim.index.ball_qpos : sim.index.ball_qpos + 3] = palm + 0.25 * away
    mujoco.mj_forward(sim.model, sim.data)
    assert vision.centroid(0) is None, "hidden behind the palm from camera 0"
    sim.data.qpos[sim.index.ball_qpos : sim.index.ball_qpos + 3] = palm - 0.5 * away
    mujoco.mj_forward(sim.model, sim.data)
    assert vision.centroid(0) is not None, "in front of the palm it is seen"
