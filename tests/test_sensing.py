"""Realistic sensing and actuation (issue 29): each knob changes what the controller sees
(or the torque it gets) and nothing else."""

import math

import numpy as np
import pytest

from catchmap.arm.robot import Robot
from catchmap.ball.scenarios import generate_throws
from catchmap.control.hold_pose import HoldPose
from catchmap.errors import InvalidParameter
from catchmap.evaluation.episode import build_rig, simulate
from catchmap.perception.stereo import StereoVision, VisionConfig
from catchmap.sim.joints import JointConfig, JointPath
from catchmap.sim.simulation import Simulation


class _Recording:
    """A controller that records what it was given, and what it commanded."""

    def __init__(self, inner):
        self.inner, self.seen, self.commands = inner, [], []

    def reset(self):
        self.seen, self.commands = [], []
        self.inner.reset()

    @property
    def watching(self):
        return getattr(self.inner, "watching", True)

    def step(self, time_s, ball, joints):
        self.seen.append((np.array(joints.q), np.array(joints.qd)))
        command = self.inner.step(time_s, ball, joints)
        self.commands.append(np.array(command.tau))
        return command


def _run(joint_config, controller=None):
    """One paper throw through ``controller`` (default: the direct one), the truth of each
    step (arm q, q̇ before it; the ball) and what the controller saw."""
    from catchmap.control.registry import make_controller
    from catchmap.mapping.learned import load_default_mapping

    robot = Robot()
    inner = controller or make_controller("direct", robot, load_default_mapping(robot), None)
    recording = _Recording(inner)
    rig = build_rig(controller=recording, joint_config=joint_config)
    log, trace = __import__("catchmap.evaluation.record", fromlist=["Log"]).Log(), []
    monitor = simulate(rig, generate_throws(1, seed=3)[0], log, trace)
    return rig, recording, log, trace, monitor


@pytest.mark.parametrize(
    "fields",
    [
        {"encoder_rad": math.nan},
        {"encoder_rad": -1e-4},
        {"velocity_filter_rad_s": -1.0},
        {"actuation_delay_s": 0.5},
        {"torque_bandwidth_hz": math.inf},
    ],
)
def test_joint_settings_out_of_range_are_refused_in_one_line(fields):
    with pytest.raises(InvalidParameter) as err:
        JointConfig(**fields)
    assert "\n" not in str(err.value) and "must be a number" in str(err.value)


@pytest.mark.parametrize(
    "fields",
    [
        {"calibration_deg": math.nan},
        {"calibration_mm": -1.0},
        {"focal_error": 0.5},
        {"frame_jitter_s": -1e-6},
        {"lens_k1": math.nan},
        {"lens_k2": 0.7},
        {"distortion_error": -0.01},
    ],
)
def test_camera_errors_out_of_range_are_refused_in_one_line(fields):
    with pytest.raises(InvalidParameter) as err:
        VisionConfig(**fields)
    assert "\n" not in str(err.value)


def test_encoders_quantize_what_the_controller_sees_and_nothing_else():
    """With 1 mrad encoders and exact velocities the controller's angles are whole counts
    within half a count of the truth; the ball flies as with exact joints until it first
    touches anything, and the judge reads the truth."""
    coarse = JointConfig(encoder_rad=1e-3, velocity_filter_rad_s=0.0, actuation_delay_s=0.0)
    _, seen, log, _, monitor = _run(coarse)
    q_true = np.array(log.q)  # the run's steps (the judge's shake follows them)
    q_seen = np.array([q for q, _ in seen.seen[: len(q_true)]])
    counts = q_seen / 1e-3
    assert np.allclose(counts, np.round(counts), atol=1e-6)
    assert np.max(np.abs(q_seen - q_true)) <= 0.5e-3 + 1e-12
    assert np.any(q_seen != q_true)
    # The judge reads the truth: its joint-limit margin is the true joints'.
    robot = Robot()
    true_margin = min(float(np.min(q_true - robot.q_min)), float(np.min(robot.q_max - q_true)))
    assert monitor.margin == pytest.approx(true_margin, abs=1e-12)
    seen_margin = min(float(np.min(q_seen - robot.q_min)), float(np.min(robot.q_max - q_seen)))
    assert seen_margin != true_margin


def test_the_velocity_is_the_filtered_difference_of_the_encoders():
    config = JointConfig(velocity_filter_rad_s=300.0, actuation_delay_s=0.0)
    rig, seen, log, _, _ = _run(config)
    dt = rig.sim.dt_s
    q_seen = [q for q, _ in seen.seen]
    v, w = np.zeros(4), 300.0 * dt
    measured0 = JointPath(config, 4, dt)._measure(rig.q_start)
    previous = measured0
    for k, (q, qd) in enumerate(seen.seen[:400]):
        v = (v + w * (q - previous) / dt) / (1 + w)
        np.testing.assert_allclose(qd, v, rtol=1e-9, atol=1e-9)
        previous = q_seen[k]
    true_speed = np.abs(np.array(log.q[1:400]) - np.array(log.q[:399])).max()
    assert true_speed > 0  # the arm moved: the filter was tried on a motion


def test_the_actuation_delay_gives_the_arm_the_previous_command():
    """One step's delay: the torque MuJoCo applies at step k is the command of step k - 1
    (the first at the first step); the controller's own commands are unchanged in kind."""
    sim = Simulation()
    path = JointPath(JointConfig(encoder_rad=0.0, velocity_filter_rad_s=0.0), 4, sim.dt_s)
    commands = [np.full(4, float(k)) for k in range(5)]
    applied = [path.actuate(c) for c in commands]
    np.testing.assert_array_equal(applied[0], commands[0])
    for k in range(1, 5):
        np.testing.assert_array_equal(applied[k], commands[k - 1])


def test_the_loop_applies_each_throws_commands_one_step_late():
    """In the closed loop (and its shake), the torque MuJoCo is given at step k is the
    controller's command of step k - 1, the first at the first step, throw after throw on
    one rig: nothing carries over from the throw before."""
    from catchmap.control.registry import make_controller
    from catchmap.mapping.learned import load_default_mapping

    robot = Robot()
    recording = _Recording(make_controller("direct", robot, load_default_mapping(robot), None))
    config = JointConfig(encoder_rad=0.0, velocity_filter_rad_s=0.0, actuation_delay_s=0.001)
    rig = build_rig(controller=recording, joint_config=config)
    applied, step = [], rig.sim.step
    rig.sim.step = lambda tau, fingers=None: (applied.append(np.array(tau)), step(tau, fingers))
    for throw in generate_throws(2, seed=5):
        applied.clear()
        simulate(rig, throw)
        commands = recording.commands
        assert len(applied) == len(commands) > 1000
        np.testing.assert_array_equal(applied[0], commands[0])
        np.testing.assert_array_equal(np.array(applied[1:]), np.array(commands[:-1]))


def test_the_torque_bandwidth_lags_a_step_of_torque():
    dt = 0.001
    path = JointPath(JointConfig(0.0, 0.0, 0.0, torque_bandwidth_hz=50.0), 1, dt)
    out = [float(path.actuate(np.array([0.0 if k == 0 else 1.0]))[0]) for k in range(200)]
    tau_s = 1.0 / (2 * math.pi * 50.0)
    k = round(tau_s / dt) + 1
    assert 0.55 < out[k] < 0.72  # about 1 - 1/e one time constant after the step
    assert out[-1] == pytest.approx(1.0, abs=1e-6)


def test_the_calibration_error_moves_the_real_cameras_not_the_model():
    """The triangulation's cameras are the scene's; the real ones are off by exactly the
    configured angle, distance and focal factor, in directions fixed by the seed."""
    sim = Simulation()
    exact = StereoVision(sim, _lens_only(lens_k1=0.0))
    error = dict(calibration_deg=0.5, calibration_mm=2.0, focal_error=0.01, lens_k1=0.0)
    vision = StereoVision(sim, VisionConfig(**error))
    again = StereoVision(sim, VisionConfig(**error))
    for model, real, reference, twin in zip(
        vision.cameras, vision.real_cameras, exact.cameras, again.real_cameras, strict=True
    ):
        np.testing.assert_array_equal(model.packed, reference.packed)
        turn = real.R @ model.R.T
        angle = math.degrees(math.acos(np.clip((np.trace(turn) - 1) / 2, -1, 1)))
        assert angle == pytest.approx(0.5, abs=1e-9)
        assert np.linalg.norm(real.c - model.c) == pytest.approx(2e-3, abs=1e-12)
        assert abs(real.f / model.f - 1) == pytest.approx(0.01, abs=1e-12)
        np.testing.assert_array_equal(real.packed, twin.packed)
    for model, real in zip(exact.cameras, exact.real_cameras, strict=True):
        np.testing.assert_allclose(real.packed, model.packed, atol=1e-12)


def test_jitter_moves_the_imaged_ball_along_its_velocity():
    """With jitter alone, a frame's ball is where it is plus its velocity times σ z, z the
    generator's next normal (then the pixel noise): the rasterized disc says so."""
    import copy

    from catchmap.perception.image import projected_disc

    sim = Simulation()
    sim.reset(throw=generate_throws(1, seed=4)[0])
    config = VisionConfig(calibration_deg=0, calibration_mm=0, focal_error=0,
                          frame_jitter_s=2e-4, blur_samples=1, exposure_s=0.0)  # fmt: skip
    vision = StereoVision(sim, config, compiled=False)
    vision.reset(seed=3)
    twin = copy.deepcopy(vision.rng)
    frame = vision.frame(0)
    lag = 2e-4 * twin.standard_normal()
    expected = projected_disc(
        vision.real_cameras[0], sim.ball_position() + sim.ball_velocity() * lag, sim.ball.radius
    )
    np.testing.assert_allclose(frame.discs[0], expected, atol=1e-12)
    still = projected_disc(vision.real_cameras[0], sim.ball_position(), sim.ball.radius)
    assert abs(lag) > 1e-5 and np.linalg.norm(np.asarray(expected[:2]) - still[:2]) > 0.01


def test_jitter_moves_the_rendered_ball_and_leaves_the_simulation_as_it_was():
    """Rendered, MuJoCo draws the ball where the frame's own instant has it (moved along
    its velocity by the lag, drawn as σ z from the vision's generator); the simulation's
    state is the same afterwards, bit for bit."""
    import copy

    import mujoco

    from catchmap.perception.detector import find_blobs

    sim = Simulation()
    sim.reset(throw=generate_throws(1, seed=4)[0])
    for _ in range(120):  # the ball in both cameras' views, well inside the images
        sim.step(np.zeros(4))
    vision = StereoVision(sim, _lens_only(frame_jitter_s=1e-3, pixel_noise=0.0), mode="rendered")
    try:
        before = (sim.data.geom_xpos.copy(), sim.data.xpos.copy(), sim.data.qpos.copy())
        v, lag = sim.ball_velocity(), 2e-2  # a long lag, for a move of several pixels
        moved = vision._ballness(0, v * lag)
        for a, b in zip(before, (sim.data.geom_xpos, sim.data.xpos, sim.data.qpos), strict=True):
            np.testing.assert_array_equal(a, b)
        # The image is the one of a world whose ball really is there.
        world = mujoco.MjData(sim.model)
        mujoco.mj_copyData(world, sim.model, sim.data)
        index = sim.index.ball_qpos
        world.qpos[index : index + 3] += v * lag
        mujoco.mj_kinematics(sim.model, world)
        real = vision.sim.data
        try:
            vision.sim.data = world
            there = vision._ballness(0)
        finally:
            vision.sim.data = real
        np.testing.assert_array_equal(moved, there)

        def centroid(image):
            return max(find_blobs(image, 0.5), key=lambda b: b.area).uv

        cam, p = vision.real_cameras[0], sim.data.geom_xpos[vision.ball_geom]
        expected = cam.project(p + v * lag)[0] - cam.project(p)[0]
        shifted = centroid(moved) - centroid(vision._ballness(0))
        assert np.linalg.norm(expected) > 4.0
        assert np.linalg.norm(shifted - expected) < 0.1 * np.linalg.norm(expected)
        # A frame draws its lag from the generator: sigma times its next normal.
        vision.reset(seed=5)
        twin = copy.deepcopy(vision.rng)
        drawn = vision.frame(0).background
        shift = v * (1e-3 * twin.standard_normal())
        np.testing.assert_array_equal(drawn, vision._ballness(0, shift))
    finally:
        vision.close()


def test_jitter_and_calibration_change_the_measurements_not_the_ball():
    """The same throw seen with and without the cameras' errors: the measured points move
    (a few mm), the simulated ball does not."""
    throw = generate_throws(1, seed=4)[0]
    exact = dict(calibration_deg=0.0, calibration_mm=0.0, focal_error=0.0, frame_jitter_s=0.0)
    points = {}
    for name, config in (("exact", VisionConfig(**exact)), ("real", VisionConfig())):
        rig = build_rig(
            controller=HoldPose(Robot()), vision="stereo", vision_config=config,
            joint_config=JointConfig.exact(),
        )  # fmt: skip
        rig.sim.reset(rig.q_start, throw)
        rig.sensor.reset(seed=1)
        seen, balls = [], []
        for _ in range(150):
            t = float(rig.sim.data.time)
            for m in rig.sensor.vision.update(t):
                if m.p is not None:
                    seen.append(m.p)
            balls.append(rig.sim.ball_position())
            rig.sim.step(np.zeros(4))
        points[name] = (np.array(seen), np.array(balls))
    (a, ball_a), (b, ball_b) = points["exact"], points["real"]
    np.testing.assert_array_equal(ball_a, ball_b)
    n = min(len(a), len(b))
    shift = np.linalg.norm(a[:n] - b[:n], axis=1)
    assert n > 50 and 1e-4 < np.median(shift) < 0.05


def _lens_only(**lens) -> VisionConfig:
    return VisionConfig(calibration_deg=0, calibration_mm=0, focal_error=0, **lens)


def test_the_lens_distorts_the_real_images_and_the_model_corrects_them():
    """The real cameras have the configured lens, the model's is off by the error; the
    lens moves a point by k1 r² + k2 r⁴ of its radius; the exact model undoes it to
    rounding and an imperfect one leaves the residual the coefficients' error gives."""
    sim = Simulation()
    vision = StereoVision(sim, _lens_only(lens_k1=-0.2, lens_k2=0.03, distortion_error=0.1))
    for real, model in zip(vision.real_cameras, vision.cameras, strict=True):
        assert (real.k1, real.k2) == (-0.2, 0.03)
        sign = model.k1 / real.k1 - 1  # the error's sign, drawn once for this camera
        assert abs(sign) == pytest.approx(0.1) and model.k2 / real.k2 - 1 == pytest.approx(sign)
        corner = (real.cx + 60.0, real.cy - 50.0)
        u, v, scale = real.distort(*corner)
        x, y = 60.0 / real.f, -50.0 / real.f
        r2 = x * x + y * y
        assert scale == pytest.approx(1 - 0.2 * r2 + 0.03 * r2 * r2, rel=1e-14)
        assert (u - real.cx, v - real.cy) == pytest.approx((60.0 * scale, -50.0 * scale))
        assert np.linalg.norm(np.subtract((u, v), corner)) > 3.0  # the lens moved it
        np.testing.assert_allclose(real.undistort((u, v)), corner, atol=1e-9)
        residual = np.linalg.norm(model.undistort((u, v)) - corner)
        shift = np.linalg.norm(np.subtract((u, v), corner))
        assert 0.05 * shift < residual < 0.2 * shift  # about the model's 10% error


def test_the_lens_moves_the_imaged_ball_and_the_correction_brings_it_back():
    """A ball far off the optical axis: its disc moves by the lens, and the triangulated
    point from the corrected centroids is the ball's (the lens alone, no error)."""
    from catchmap.perception.image import projected_disc
    from catchmap.perception.triangulation import triangulate

    sim = Simulation()
    plain = StereoVision(sim, _lens_only(lens_k1=0.0))
    lens = StereoVision(sim, _lens_only(lens_k1=-0.15, distortion_error=0.0))
    ball = np.array([0.7, 0.3, 0.6])  # 30-40 px off both cameras' axes
    discs = [projected_disc(cam, ball, 0.04) for cam in lens.real_cameras]
    pinhole = [projected_disc(cam, ball, 0.04) for cam in plain.real_cameras]
    assert (
        min(np.hypot(a[0] - b[0], a[1] - b[1]) for a, b in zip(discs, pinhole, strict=True)) > 0.4
    )
    uvs = [cam.undistort(d[:2]) for cam, d in zip(lens.cameras, discs, strict=True)]
    point, _ = triangulate(lens.cameras, uvs)
    np.testing.assert_allclose(point, ball, atol=1e-9)
    raw, _ = triangulate(lens.cameras, [np.array(d[:2]) for d in discs])
    assert np.linalg.norm(raw - ball) > 1e-3  # uncorrected, the point would be off


def test_rendered_images_are_a_pinholes_and_the_model_holds_the_residual():
    """MuJoCo renders a pinhole's image: the real cameras have no lens, the model's lens is
    the coefficients' error alone, of the sign the rasterized rig's model has."""
    sim = Simulation()
    lens = _lens_only(lens_k1=-0.2, lens_k2=0.03, distortion_error=0.1)
    rendered = StereoVision(sim, lens, mode="rendered")
    rasterized = StereoVision(sim, lens)
    try:
        for real, model, other in zip(
            rendered.real_cameras, rendered.cameras, rasterized.cameras, strict=True
        ):
            assert (real.k1, real.k2) == (0.0, 0.0)
            # The residual of the correction, real minus model, is the same in both modes.
            assert 0.0 - model.k1 == pytest.approx(-0.2 - other.k1, abs=1e-15)
            assert 0.0 - model.k2 == pytest.approx(0.03 - other.k2, abs=1e-15)
    finally:
        rendered.close()


def test_a_measurements_covariance_is_the_lensed_pixels_own():
    """The centroid's error is in the lens's pixels: the point's covariance is σ² (JᵀJ)⁻¹
    with J the Jacobian of each camera's lensed pixel of the point (finite differences of
    distort ∘ project here); off the axis a barrel lens makes it larger than a pinhole's."""
    from catchmap.perception.triangulation import point_covariance

    sim = Simulation()
    lens = StereoVision(sim, _lens_only(lens_k1=-0.2, lens_k2=0.03, distortion_error=0.0))
    plain = StereoVision(sim, _lens_only(lens_k1=0.0))
    p, sigma, h = np.array([0.7, 0.3, 0.6]), 0.09, 1e-6

    def lensed(cam, q):
        uv = cam.project(q)[0]
        return np.array(cam.distort(float(uv[0]), float(uv[1]))[:2])

    rows = []
    for cam in lens.cameras:
        rows.append(
            np.column_stack(
                [(lensed(cam, p + h * e) - lensed(cam, p - h * e)) / (2 * h) for e in np.eye(3)]
            )
        )
    J = np.vstack(rows)
    expected = sigma**2 * np.linalg.inv(J.T @ J)
    np.testing.assert_allclose(point_covariance(lens.cameras, p, sigma), expected, rtol=1e-6)
    pinhole = point_covariance(plain.cameras, p, sigma)
    assert np.trace(expected) > 1.05 * np.trace(pinhole)


def test_a_point_past_the_lens_fold_is_not_imaged():
    """Past the radial map's fold the polynomial would draw a far-off-axis point back
    inside the image: it is outside the lens's field, no disc."""
    from catchmap.perception.image import projected_disc

    vision = StereoVision(Simulation(), _lens_only(lens_k1=0.3, lens_k2=-0.3))
    cam = vision.real_cameras[0]
    assert 0.0 < cam.fold_r2 < 2.0 and not cam.lens_folds()
    inside = math.sqrt(cam.fold_r2) * 0.9
    beyond = math.sqrt(cam.fold_r2) * 1.1
    for r, seen in ((inside, True), (beyond, False)):
        ray = cam.R.T @ np.array([r, 0.0, 1.0])  # r off the axis, 1 m deep
        disc = projected_disc(cam, cam.c + ray, 0.04)
        assert (disc is not None) == seen


def test_a_lens_that_folds_the_image_is_refused_in_one_line():
    with pytest.raises(InvalidParameter) as err:
        StereoVision(Simulation(), VisionConfig(lens_k1=-0.45))
    assert "\n" not in str(err.value) and "folds" in str(err.value)


def test_a_rig_that_cannot_be_built_in_a_worker_ends_the_campaign_in_one_line(tmp_path):
    """The pool's initializer raising started a new worker for ever (a hang): now the
    first throw says why, and nothing is written."""
    import subprocess
    import sys

    out = tmp_path / "e.json"
    argv = ["eval", "--n", "3", "--lens-k1", "-0.45", "--workers", "2", "--json", str(out)]
    run = subprocess.run(
        [sys.executable, "-m", "catchmap", *argv], capture_output=True, text=True, timeout=300
    )
    last = run.stderr.replace("\r", "\n").strip().splitlines()[-1]
    assert run.returncode == 1 and last.startswith("catchmap eval: error: lens distortion")
    assert not out.exists()
