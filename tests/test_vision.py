"""Cameras, centroids, triangulation and the ball estimator."""

from dataclasses import replace

import numpy as np
import pytest

from catchmap.ball.flight import flight_states
from catchmap.ball.scenarios import SCENARIOS, generate_throws
from catchmap.perception.detector import BallDetector
from catchmap.perception.estimator import BallEstimator, EstimatorConfig
from catchmap.perception.image import Frame, background, projected_disc
from catchmap.perception.stereo import StereoVision, VisionConfig
from catchmap.perception.triangulation import point_covariance, triangulate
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

    exact = dict(calibration_deg=0.0, calibration_mm=0.0, focal_error=0.0, frame_jitter_s=0.0)
    exact.update(lens_k1=0.0)  # MuJoCo renders a pinhole's image
    fast = StereoVision(sim, VisionConfig(pixel_noise=0.0, **exact))
    rendered = StereoVision(sim, VisionConfig(**exact), mode="rendered")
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


def test_a_deflected_ball_restarts_the_track_on_its_new_path():
    """A deflection moves every later measurement out of the gate: the run of them is a
    flight of its own, so the track restarts on it (before: it was gated out until lost,
    and stereo catches of deflected throws failed on a 5-25 cm wrong estimate)."""
    throw = generate_throws(1, seed=77, scenario="deflect")[0]
    states = flight_states(throw)
    rng = np.random.default_rng(1)
    estimator = BallEstimator()
    errors = _feed(estimator, states, noise=0.003, rng=rng)
    k = int(np.searchsorted(states.t_s, throw.deflection.t_s))
    assert estimator.manoeuvres == 1 and estimator.confirmed
    assert np.nanmax(errors[k + 60 :, 0]) < 0.01  # on the new path within 60 ms
    # The same flight undisturbed never restarts, nor does a burst of scattered outliers.
    calm = BallEstimator()
    plain = flight_states(replace(throw, deflection=None))
    lost = {j: rng.normal(0, 0.3, 3) for j in range(200, 215)}
    for j, t in enumerate(plain.t_s):
        calm.update(t, plain.p[j] + (lost[j] if j in lost else rng.normal(0, 0.003, 3)))
    assert calm.manoeuvres == 0 and calm.rejected >= 10


def test_a_slow_camera_does_not_mistake_gated_samples_for_a_new_path():
    """At 250 fps the real ball (drag, mass and size off the nominal) is gated now and
    then; three such samples over 8 ms once made a path to restart on, a velocity 1 m/s
    uncertain, and this catch was lost. A new path needs MANOEUVRE_SAMPLES of them."""
    from catchmap.evaluation.episode import build_rig, run_throw

    throw = generate_throws(16, seed=4242)[15]
    rig = build_rig(vision="stereo", vision_config=VisionConfig(rate_hz=250))
    record = run_throw(throw, rig)
    assert rig.sensor.estimator.manoeuvres == 0
    assert record.success and record.est_pos_error_m < 0.01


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


def _moving_frames(positions, width=128, height=128, rho=2.0, back=None, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    for u, v in positions:
        yield Frame(width, height, [(u, v, rho)], back, noise, rng)


def test_the_detector_follows_the_image_not_the_truth(sim):
    """Frames showing a ball where the simulation's ball is not: perception follows them."""
    import mujoco

    # The Python path, whose frames can be replaced (the compiled exposure forms them in C,
    # bit for bit these: tests/test_compiled_exposure.py).
    vision = StereoVision(sim, VisionConfig(pixel_noise=0.02), compiled=False)
    sim.reset()
    adr = sim.index.ball_qpos
    sim.data.qpos[adr : adr + 3] = (2.5, 0.3, 1.5)  # the truth
    mujoco.mj_forward(sim.model, sim.data)
    start, step = np.array([1.2, -0.2, 1.1]), np.array([-0.004, 0.001, 0.0005])
    shown = {"p": start.copy()}

    def fake_frame(k):
        disc = projected_disc(vision.cameras[k], shown["p"], 0.04)
        return Frame(128, 128, [disc], None, 0.02, vision.rng)

    vision.frame = fake_frame
    vision.reset(seed=1)
    points = []
    for k in range(20):
        shown["p"] = start + k * step
        for m in vision.update(k * 1e-3 + 10.0):
            if m.p is not None:
                points.append((m.p, start + round((m.t_s - 10.0) * 1e3) * step))
    assert len(points) >= 10
    for measured, image_ball in points:
        assert np.linalg.norm(measured - image_ball) < 0.02  # a fraction of a pixel
        assert np.linalg.norm(measured - sim.ball_position()) > 1.0


def test_acquisition_ignores_a_static_distractor_and_reacquires():
    back = background(128, 128, clutter=0.2, distractor=True, seed=3)
    detector = BallDetector()
    path = [(20.0 + 0.6 * k, 30.0 + 0.3 * k) for k in range(30)]
    found = [detector.detect(f) for f in _moving_frames(path, back=back, noise=0.03)]
    hits = [(uv, p) for uv, p in zip(found, path, strict=True) if uv is not None]
    assert len(hits) >= 25
    assert all(np.linalg.norm(uv - p) < 0.3 for uv, p in hits)
    # The ball vanishes (occluded) for a while, then reappears elsewhere: found again.
    empty = Frame(128, 128, [], back, 0.03, np.random.default_rng(4))
    for _ in range(5):
        assert detector.detect(empty) is None
    assert not detector.tracking
    later = [(90.0 - 0.5 * k, 80.0) for k in range(5)]
    again = [detector.detect(f) for f in _moving_frames(later, back=back, noise=0.03)]
    assert again[-1] is not None and np.linalg.norm(again[-1] - later[-1]) < 0.3


def test_a_slow_camera_keeps_the_ball_it_acquired():
    """At 30 fps the ball moves 12 px between frames, more than the tracking window: the
    first velocity comes from the blob it moved from all the same, and the window follows
    it from the second frame on (at 1 kHz the reach is the window, as before)."""
    path = [(10.0 + 12.0 * k, 40.0 + 5.0 * k) for k in range(8)]
    slow = BallDetector(frame_period_s=1 / 30)
    found = [slow.detect(f) for f in _moving_frames(path, noise=0.02)]
    assert all(uv is not None for uv in found[1:])
    assert all(np.linalg.norm(uv - p) < 0.3 for uv, p in zip(found[1:], path[1:], strict=True))
    fast = BallDetector()  # sized for 1 kHz: the same jumps lose the ball
    assert fast.reach_px == fast.window_px
    assert sum(fast.detect(f) is not None for f in _moving_frames(path, noise=0.02)) < 7


def test_only_image_formation_reads_the_true_ball():
    import ast
    import re
    from pathlib import Path

    import catchmap.perception as perception

    readers = set()
    for path in Path(perception.__file__).parent.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef):
                names = {n.attr for n in ast.walk(node) if isinstance(n, ast.Attribute)}
                if names & {"ball_position", "ball_velocity"}:
                    readers.add(f"{path.stem}.{node.name}")
    # The camera images (formation) and the ideal sensor, which is the truth by definition.
    assert readers == {"stereo.frame", "pipeline.__call__"}, readers
    # In the C, the compiled exposure reads the true ball from mjData to form the images
    # (its discs and its occlusion ray), and nothing else reads the simulation's state.
    c_readers = set()
    for path in Path(perception.__file__).parent.glob("*.c"):
        for body in re.split(r"\n(?=[^\s{}])", path.read_text()):
            header = re.match(r"[\w\s\*]+?\b(\w+)\(", body)
            if header and re.search(r"\bd->(qpos|qvel|xpos|xquat|sensordata)", body):
                c_readers.add(f"{path.stem}.{header.group(1)}")
    assert c_readers == {"exposure.cm_stereo_expose"}, c_readers


def test_a_window_wholly_outside_the_image_is_empty():
    from catchmap.perception.image import Frame

    background = np.full((128, 128), 0.2)
    frame = Frame(128, 128, [], background, 0.05, np.random.default_rng(0))
    for window in ((-20, 10, -4, 30), (10, -20, 30, -4), (140, 10, 150, 30)):
        assert frame.pixels(*window).size == 0, window
    assert frame.pixels(-4, -4, 4, 4).shape == (4, 4)


def test_a_point_carries_the_covariance_of_its_geometry(cameras):
    """The scene's cameras face each other across y: depth along their baseline is seen
    poorly. The first-order covariance says how poorly, axis by axis, and matches the
    scatter of points triangulated from noisy centroids."""
    rng = np.random.default_rng(3)
    p, sigma_px = np.array([1.6, 0.1, 1.2]), 0.1
    truth = [cam.project(p)[0] for cam in cameras]
    points = np.array(
        [
            triangulate(cameras, [uv + rng.normal(0.0, sigma_px, 2) for uv in truth])[0]
            for _ in range(2000)
        ]
    )
    model = point_covariance(cameras, p, sigma_px)
    np.testing.assert_allclose(np.diag(model), np.diag(np.cov(points.T)), rtol=0.15)
    assert model[1, 1] > 10 * max(model[0, 0], model[2, 2])


def _measured_flight(vision_config):
    """A paper throw seen by the stereo pipeline with the arm held: (each measurement,
    the true ball position at every millisecond)."""
    from catchmap.evaluation.episode import build_rig

    rig = build_rig(vision="stereo", vision_config=vision_config)
    sim, vision = rig.sim, rig.sensor.vision
    sim.reset(rig.q_start, generate_throws(1, seed=8)[0])
    vision.reset(seed=1)
    truth, measurements = {}, []
    while sim.data.time < 0.2:
        q, _ = sim.arm_state()
        truth[round(sim.data.time * 1e6)] = sim.ball_position()
        seen = vision.update(float(sim.data.time))
        measurements += [m for m in seen if m.p is not None and m.t_s > 0.002]
        sim.step(rig.robot.inverse_dynamics(q, np.zeros(4), np.zeros(4)), None)
    return measurements, truth


def test_a_smeared_ball_is_measured_at_the_middle_of_its_exposure():
    """The disc is smeared over the ball's motion in the exposure (0.5 ms): its centroid
    is the ball half an exposure before the frame's time, and that is the measurement's
    stamp (stamped at the frame's time, it lagged the ball by ~2 mm along the flight)."""
    # The calibration exact and the exposures on time: the stamp is what is measured here.
    exact = dict(calibration_deg=0.0, calibration_mm=0.0, focal_error=0.0, frame_jitter_s=0.0)
    config = VisionConfig(exposure_s=0.002, pixel_noise=0.0, **exact)
    measurements, truth = _measured_flight(config)
    assert len(measurements) > 100
    for m in measurements:
        assert m.cov.shape == (3, 3) and np.all(np.linalg.eigvalsh(m.cov) > 0)
    # The error along the flight (depth across the baseline is noisy; this is a bias).
    along = {0.0: [], 0.001: []}
    for m in measurements:
        v = _truth_at(truth, m.t_s + 0.0005) - _truth_at(truth, m.t_s - 0.0005)
        for lag in along:
            along[lag].append((m.p - _truth_at(truth, m.t_s + lag)) @ v / np.linalg.norm(v))
    assert abs(np.mean(along[0.0])) < 0.001 and abs(np.mean(along[0.001])) > 0.005


def _truth_at(truth: dict, t_s: float) -> np.ndarray:
    """The true ball at ``t_s``, linear between the logged milliseconds."""
    k0 = 1000 * int(np.floor(t_s * 1e3 + 1e-6))
    w = (t_s * 1e6 - k0) / 1000
    return (1 - w) * truth[k0] + w * truth[k0 + 1000]


def _filter_noisy(states, noise, cov):
    """The estimator fed the flight plus ``noise``, told ``cov`` (or not): the time of its
    first restart on a new path (or None), and its refused measurements."""
    estimator, t_restart = BallEstimator(), None
    for k, t in enumerate(states.t_s):
        estimator.update(t, states.p[k] + noise[k], cov)
        if estimator.manoeuvres and t_restart is None:
            t_restart = t
    return t_restart, estimator


def test_the_filter_weighs_each_axis_by_its_measurement_covariance():
    """Depth noise 8x the lateral (as across the scene's baseline). With one isotropic
    bound (6 mm) the gate refuses good depth measurements and lets a deflected flight's
    lateral drift in for longer; told each measurement's covariance it refuses almost
    none and restarts on the deflected path sooner. A covariance that is not one (NaN,
    not positive definite, the wrong shape) falls back to the bound."""
    R = np.diag([0.0015, 0.012, 0.0015]) ** 2
    rng = np.random.default_rng(4)
    states = flight_states(generate_throws(1, seed=5)[0])
    noise = rng.multivariate_normal(np.zeros(3), R, len(states.t_s))
    assert _filter_noisy(states, noise, R)[1].rejected <= 2
    assert _filter_noisy(states, noise, None)[1].rejected >= 10
    for seed in (77, 78, 79):
        throw = generate_throws(1, seed=seed, scenario="deflect")[0]
        states = flight_states(throw)
        noise = rng.multivariate_normal(np.zeros(3), R, len(states.t_s))
        told, _ = _filter_noisy(states, noise, R)
        isotropic, _ = _filter_noisy(states, noise, None)
        assert throw.deflection.t_s < told < isotropic - 0.01
    for bad in (np.full((3, 3), np.nan), -np.eye(3), np.eye(2), "R"):
        estimator = BallEstimator()
        for k in range(60):
            estimator.update(states.t_s[k], states.p[k] + noise[k], bad)
        assert estimator.confirmed and np.all(np.isfinite(estimator.x))


def test_a_disc_cut_by_the_image_border_is_not_triangulated(sim):
    """Where a throw enters the view, the first frames show part of the disc: its centroid
    was 9-15 mm off the ball, and a filter told the measurements were good to 2-3 mm
    confirmed on them with a 2 m/s wrong velocity. Such a pair is not triangulated."""
    sim.reset()
    vision = StereoVision(sim)
    cam = vision.cameras[0]
    inside = np.array([1.6, 0.0, 1.2])
    uvs = [c.project(inside)[0] for c in vision.cameras]
    assert not vision._cut(list(zip(vision.cameras, uvs, strict=True)), inside)
    # The same depth, moved along the camera's image u axis to the border.
    depth = float(cam.R[2] @ (inside - cam.c))
    for u in (0.3, 1.0, cam.width - 1.0):
        ray = cam.ray(np.array([u, cam.cy]))
        p = cam.c + ray * depth / float(cam.R[2] @ ray)
        uvs = [c.project(p)[0] for c in vision.cameras]
        assert vision._cut(list(zip(vision.cameras, uvs, strict=True)), p)
    ray = cam.ray(np.array([6.0, cam.cy]))
    p = cam.c + ray * depth / float(cam.R[2] @ ray)
    uvs = [c.project(p)[0] for c in vision.cameras]
    assert not vision._cut(list(zip(vision.cameras, uvs, strict=True)), p)
