"""High-speed stereo vision from images alone: two 128×128 cameras at up to 1 kHz.

Each exposure forms each camera's image (:mod:`catchmap.perception.image`: the ball's disc
with motion blur, background clutter, a distractor, pixel noise; or in the rendered mode
MuJoCo's rendered RGB frame, colour-keyed, with the same noise); the arm and hand occlude
the ball, it can leave the image, frames can be lost. Each camera's
:class:`catchmap.perception.detector.BallDetector` finds the ball in its images alone;
the two centroids are triangulated (DLT, refined), and a pair whose rays do not meet
(reprojection error above a bound) is no measurement. Measurements arrive ``latency_s``
after their exposure.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from catchmap import linalg
from catchmap.ball.params import DEFAULT_BALL
from catchmap.errors import InvalidParameter
from catchmap.perception import native
from catchmap.perception.camera import PinholeCamera
from catchmap.perception.detector import MIN_FILL, BallDetector, find_blobs
from catchmap.perception.exposure import CompiledExposure
from catchmap.perception.image import Frame, background, projected_disc
from catchmap.perception.triangulation import point_covariance, triangulate


@dataclass(frozen=True)
class VisionConfig:
    """The vision system.

    Attributes:
        width, height: image size [px]. rate_hz: frame rate [Hz].
        latency_s: exposure plus processing, from exposure to measurement [s].
        pixel_noise: standard deviation of the pixel intensity noise [fraction of full
            scale]. threshold: binarization level [fraction of full scale].
        frame_loss: probability that a frame is lost [-]. seed: of the noise.
        supersample: sub-pixel samples per axis when rasterizing the disc.
        exposure_s: exposure time: the ball's disc is smeared over its motion in it [s].
        blur_samples: positions of the ball averaged over the exposure.
        clutter: amplitude of a static background texture [fraction of full scale].
        distractor: a static bright ball-sized blob in each camera's background.
        window_px: half-size of the detector's tracking window [px].
        lost_frames: frames without the ball before the detector searches the full frame.
        max_reprojection_px: a stereo pair whose triangulated point reprojects worse than
            this is rejected (the two cameras did not see the same thing) [px].
        calibration_deg, calibration_mm, focal_error: the cameras' calibration error: each
            real camera (the one that forms the images) is turned by ``calibration_deg``
            about an axis, moved by ``calibration_mm`` and its focal length off by the
            fraction ``focal_error`` from the calibration the triangulation uses; the
            directions (and the focal error's sign) are drawn once from ``seed``, a fixed
            rig. Defaults 0.1°, 0.5 mm, 0.1%: a few times a stereo calibration's formal 1σ
            (Kalibr's reports: 0.02-0.17°, 0.03-0.3 mm, 0.02-0.07%), a judgement of a good
            calibration's real error, not a published figure.
        lens_k1, lens_k2: the real lenses' radial distortion (Brown's model as OpenCV's
            k1, k2, on the normalized image; :class:`PinholeCamera`); default -0.1, 0: a
            mild barrel (a pinhole corner of these images moved 8.7 px), a judgement for a
            70° machine-vision lens, not a published figure. distortion_error: the
            calibration's lens model, by which each centroid is corrected before the
            triangulation, has each camera's coefficients off by this fraction (its sign
            drawn once from ``seed``); default 0.02: 0.22-0.27 px left where the pinhole's
            corner is imaged, 0.37-0.47 px at the images' corners, at and above a good
            calibration's RMS reprojection error (0.1-0.3 px): a pessimistic judgement
            (``scripts/experiments/lens_residual.py``).
        frame_jitter_s: each exposure happens at its time plus a normal error of this
            standard deviation [s], the measurement stamped with its nominal time
            (hardware-triggered high-speed cameras: within a line time, about 12 µs,
            pco.panda's manual); in both modes the ball is imaged moved along its
            velocity by the error (rendered: MuJoCo draws it there).
        centroid_sigma_px: the detector's centroid error, each of u and v [px]: each
            measurement carries the covariance it gives through the triangulation (0: none,
            the estimator's isotropic ``meas_sigma_m`` instead). Measured at the default
            cameras: 0.08-0.10 px against the true projection, 0.088 from the triangulation
            residuals (``scripts/experiments/calibrate_centroid.py``); recalibrate for other
            cameras.
    """

    width: int = 128
    height: int = 128
    rate_hz: float = 1000.0
    latency_s: float = 0.002
    pixel_noise: float = 0.05
    threshold: float = 0.5
    frame_loss: float = 0.0
    seed: int = 0
    supersample: int = 4
    exposure_s: float = 0.0005
    blur_samples: int = 3
    clutter: float = 0.0
    distractor: bool = False
    window_px: int = 8
    lost_frames: int = 3
    max_reprojection_px: float = 2.0
    centroid_sigma_px: float = 0.09
    calibration_deg: float = 0.1
    calibration_mm: float = 0.5
    focal_error: float = 0.001
    frame_jitter_s: float = 12e-6
    lens_k1: float = -0.1
    lens_k2: float = 0.0
    distortion_error: float = 0.02

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8 or self.rate_hz <= 0 or self.latency_s < 0:
            raise InvalidParameter("vision needs images of >= 8 px, a positive rate, latency >= 0")
        if not 0 <= self.frame_loss < 1 or not 0 < self.threshold < 1 or self.pixel_noise < 0:
            raise InvalidParameter("frame_loss in [0, 1), threshold in (0, 1), noise >= 0")
        if self.exposure_s < 0 or self.blur_samples < 1 or not 0 <= self.clutter < 1:
            raise InvalidParameter("exposure >= 0, blur samples >= 1, clutter in [0, 1)")
        if self.window_px < 2 or self.lost_frames < 0 or not self.max_reprojection_px > 0:
            raise InvalidParameter("window >= 2 px, lost frames >= 0, reprojection bound > 0")
        errors = (
            ("calibration_deg", self.calibration_deg, 10.0),
            ("calibration_mm", self.calibration_mm, 100.0),
            ("focal_error", self.focal_error, 0.2),
            ("frame_jitter_s", self.frame_jitter_s, 0.001),
            ("distortion_error", self.distortion_error, 0.5),
        )
        for name, value, most in errors:
            if not 0 <= value <= most:
                raise InvalidParameter(f"{name} must be a number from 0 to {most:g}, got {value}")
        for name, value, most in (("lens_k1", self.lens_k1, 0.5), ("lens_k2", self.lens_k2, 0.5)):
            if not -most <= value <= most:
                raise InvalidParameter(
                    f"{name} must be a number from -{most:g} to {most:g}, got {value}"
                )
        if not self.centroid_sigma_px >= 0:
            raise InvalidParameter(
                f"centroid_sigma_px must be >= 0 (0: no measurement covariance), "
                f"got {self.centroid_sigma_px}"
            )


@dataclass(frozen=True)
class Measurement:
    """A triangulated ball position from the frames exposed about ``t_s`` [s] (the middle
    of the exposure: a smeared disc's centroid is the ball there); ``available_s`` is when
    the pipeline delivers it. ``uv`` holds each camera's centroid (None: not seen);
    ``cov`` the position's covariance [m²], shape (3, 3) (None: not known)."""

    t_s: float
    available_s: float
    p: np.ndarray | None
    uv: tuple
    rms_px: float
    cov: np.ndarray | None = None


class StereoVision:
    """The two cameras of the scene looking at the simulated ball.

    Args:
        sim: the :class:`catchmap.sim.simulation.Simulation` (the world the images show).
        config: the vision system. mode: ``stereo`` (rasterized disc) or ``rendered``
        (MuJoCo's RGB frames). cameras: camera names in the scene. compiled: each
        exposure's camera work in one C call where it applies
        (:class:`catchmap.perception.exposure.CompiledExposure`, bit for bit the Python
        path's); False: the Python path.
    """

    def __init__(
        self,
        sim,
        config: VisionConfig = VisionConfig(),
        mode: str = "stereo",
        cameras: tuple[str, ...] = ("cam_left", "cam_right"),
        compiled: bool = True,
    ) -> None:
        import mujoco

        if mode not in ("stereo", "rendered"):
            raise InvalidParameter(f"vision mode must be stereo or rendered, got {mode!r}")
        self.sim, self.config, self.mode = sim, config, mode
        mujoco.mj_forward(sim.model, sim.data)
        self.real_cameras, self.cameras = _rig(sim, config, mode, cameras)
        self.names = cameras
        self._native_buffers()
        self.rng = np.random.default_rng(config.seed)
        self.ball_geom = sim.model.geom("ball").id
        self.backgrounds = [
            background(config.width, config.height, config.clutter, config.distractor, k)
            for k in range(len(cameras))
        ]
        self.detectors = [
            BallDetector(
                config.threshold,
                config.window_px,
                config.lost_frames,
                frame_period_s=1.0 / config.rate_hz,
            )
            for _ in cameras
        ]
        self.queue: deque[Measurement] = deque()
        self._ray_geom = np.array([-1], dtype=np.int32)  # mj_ray writes the geom hit here
        self._period = 1.0 / config.rate_hz
        # A disc smeared over the exposure (the ball at lags 0 ... exposure_s behind the
        # frame's time) has its centroid at the ball half an exposure back; MuJoCo's
        # rendered frames are instants.
        smeared = mode == "stereo" and config.blur_samples > 1
        self._mid_exposure = 0.5 * config.exposure_s if smeared else 0.0
        self._next_exposure = 0.0
        self._renderer = None
        # With it, the detectors' states live in C: ``detectors`` serve the Python path.
        self._compiled = CompiledExposure.make(self) if compiled else None
        if mode == "rendered":
            from catchmap.sim.render import _renderer

            self._renderer = _renderer(sim.model, config.width, config.height)

    def _native_buffers(self) -> None:
        """For vision.c: fixed buffers, their addresses taken once (a NumPy address costs
        more than the copy into them)."""
        self._packed_at = [cam.packed.ctypes.data for cam in self.real_cameras]
        self._ball_in = np.empty(6)  # p, v
        self._discs_out = np.empty((self.config.blur_samples, 3))
        self._ball_p_at, self._ball_v_at = (
            x.ctypes.data for x in (self._ball_in[:3], self._ball_in[3:])
        )
        self._discs_out_at = self._discs_out.ctypes.data
        self._all_packed = np.concatenate([cam.packed for cam in self.cameras])
        self._point_in, self._cov_out = np.empty(3), np.empty((3, 3))
        self._all_packed_at, self._point_at, self._cov_out_at = (
            x.ctypes.data for x in (self._all_packed, self._point_in, self._cov_out)
        )

    def reset(self, seed: int | None = None) -> None:
        """Before a throw: no frames queued, the detectors searching; ``seed`` reseeds the
        image noise."""
        self.queue.clear()
        self._next_exposure = float(self.sim.data.time)
        for detector in self.detectors:
            detector.reset()
        if self._compiled is not None:
            self._compiled.reset()
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def frame(self, k: int) -> Frame:
        """Camera k's image of the current simulation state."""
        cfg = self.config
        if self.mode == "rendered":
            shift = None
            if cfg.frame_jitter_s > 0:  # the ball where this frame's own instant has it
                shift = self.sim.ball_velocity() * (cfg.frame_jitter_s * self.rng.standard_normal())
            ballness = self._ballness(k, shift)
            return Frame(cfg.width, cfg.height, [], ballness, cfg.pixel_noise, self.rng)
        cam, radius = self.real_cameras[k], self.sim.ball.radius
        p, v = self.sim.ball_position(), self.sim.ball_velocity()
        if cfg.frame_jitter_s > 0:  # this exposure's own instant, the stamp left nominal
            p = p + v * (cfg.frame_jitter_s * self.rng.standard_normal())
        discs = []
        lib = native.library()
        if self._occluded(cam, p):
            pass  # the arm or hand hides the ball: no disc
        elif lib is not None:
            self._ball_in[:3], self._ball_in[3:] = p, v
            n = lib.cm_discs(
                self._packed_at[k],
                self._ball_p_at,
                self._ball_v_at,
                cfg.exposure_s,
                cfg.blur_samples,
                radius,
                self._discs_out_at,
            )
            discs = self._discs_out[:n].copy()
        else:
            for j in range(cfg.blur_samples):
                lag = cfg.exposure_s * (j / max(cfg.blur_samples - 1, 1))
                disc = projected_disc(cam, p - v * lag, radius)
                if disc is not None:
                    discs.append(disc)
        back = self.backgrounds[k]
        return Frame(cfg.width, cfg.height, discs, back, cfg.pixel_noise, self.rng, cfg.supersample)

    def centroid(self, k: int):
        """A one-shot look: the largest compact blob in camera k's full frame now (no
        tracking, no motion cue), or None."""
        frame = self.frame(k)
        blobs = [
            b
            for b in find_blobs(
                frame.pixels(0, 0, frame.width, frame.height), self.config.threshold
            )
            if b.fill >= MIN_FILL
        ]
        return max(blobs, key=lambda b: b.area).uv if blobs else None

    def _occluded(self, cam: PinholeCamera, p: np.ndarray) -> bool:
        import mujoco

        direction = p - cam.c
        distance = linalg.norm(direction)
        geom = self._ray_geom
        hit = mujoco.mj_ray(
            self.sim.model, self.sim.data, cam.c, direction / distance, None, 1, -1, geom
        )
        return hit >= 0 and int(geom[0]) != self.ball_geom and hit < distance - self.sim.ball.radius

    def _ballness(self, k: int, shift=None) -> np.ndarray:
        """Camera k's rendered RGB frame keyed on the ball's colour: (R − max(G, B)) over
        the ball material's own, so a lit ball pixel is ~1 and grey surfaces 0. ``shift``
        [m]: the ball drawn moved by it (the frame's own instant; its drawn position
        alone, put back exactly once the scene is read: the simulation is not touched)."""
        data, geom = self.sim.data, self.ball_geom
        body = int(self.sim.model.geom_bodyid[geom])
        saved = None if shift is None else (data.geom_xpos[geom].copy(), data.xpos[body].copy())
        if shift is not None:
            data.geom_xpos[geom] += shift
            data.xpos[body] += shift
        try:
            self._renderer.update_scene(data, camera=self.names[k])
        finally:
            if saved is not None:
                data.geom_xpos[geom], data.xpos[body] = saved
        rgb = self._renderer.render().astype(float) / 255.0
        key = rgb[:, :, 0] - np.maximum(rgb[:, :, 1], rgb[:, :, 2])
        r, g, b, _ = self.sim.model.mat_rgba[self.sim.model.geom_matid[self.ball_geom]]
        return np.clip(key / (r - max(g, b)), 0.0, 1.5)

    def update(self, time_s: float) -> list[Measurement]:
        """Expose frames due by ``time_s`` and return the measurements delivered by then."""
        if time_s + 1e-9 >= self._next_exposure:
            self._next_exposure += self._period
            self._expose(time_s)
        out = []
        while self.queue and self.queue[0].available_s <= time_s + 1e-9:
            out.append(self.queue.popleft())
        return out

    def _expose(self, time_s: float) -> None:
        if self._compiled is not None:
            p, uvs, rms, cov = self._compiled.expose(self.rng)
        else:
            p, uvs, rms, cov = self._camera_work()
        t_s, available_s = time_s - self._mid_exposure, time_s + self.config.latency_s
        self.queue.append(Measurement(t_s, available_s, p, uvs, rms, cov))

    def _camera_work(self):
        """Both cameras' frames now: (point or None, each camera's centroid or None, the RMS
        reprojection error [px], the point's covariance or None)."""
        uvs = []
        for k, detector in enumerate(self.detectors):
            lost = self.config.frame_loss > 0 and self.rng.random() < self.config.frame_loss
            uvs.append(None if lost else detector.detect(self.frame(k)))
        seen = [(c, uv) for c, uv in zip(self.cameras, uvs, strict=True) if uv is not None]
        p, rms, cov = None, float("nan"), None
        if len(seen) >= 2:
            cams = [c for c, _ in seen]
            p, rms = triangulate(cams, [c.undistort(uv) for c, uv in seen])
            if not rms <= self.config.max_reprojection_px or self._cut(seen, p):
                p = None
            elif self.config.centroid_sigma_px > 0:
                cov = self._covariance(cams, p)
        return p, tuple(uvs), rms, cov

    def _cut(self, seen, p) -> bool:
        """Whether a camera's disc of the (nominal) ball at ``p``, through its lens,
        reaches the image's border, half a pixel of rasterization included: its centroid is
        then that of the part inside, pulled off the ball (9-15 mm where a throw enters the
        view)."""
        for cam, uv in seen:
            depth = float(cam.R[2] @ (p - cam.c))
            s = cam.scale_at_image(uv)  # the lens's scale of the disc there
            margin = cam.f * DEFAULT_BALL.radius / depth * s + 0.5 if depth > 0 else math.inf
            u, v = float(uv[0]), float(uv[1])
            if min(u, v, cam.width - u, cam.height - v) < margin:
                return True
        return False

    def _covariance(self, cams, p) -> np.ndarray:
        """:func:`point_covariance` of a point every camera saw, by buffers packed once."""
        lib = native.library()
        if lib is None or len(cams) != len(self.cameras):
            return point_covariance(cams, p, self.config.centroid_sigma_px)
        self._point_in[:] = p
        ok = lib.cm_point_covariance(
            self._all_packed_at,
            len(cams),
            self._point_at,
            self.config.centroid_sigma_px,
            self._cov_out_at,
        )
        return self._cov_out.copy() if ok else np.full((3, 3), np.nan)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _rig(sim, config: VisionConfig, mode: str, names) -> tuple[list, list]:
    """(real, calibrated) cameras. The calibration error: the real cameras form the images,
    the triangulation knows the calibrated ones. Rasterized, the real ones are the scene's
    moved off by the error; rendered, MuJoCo renders from the scene's, so the calibrated
    ones are moved off instead (the same error, the other way round). Then the lenses."""
    scene = [
        PinholeCamera.from_scene(sim.model, sim.data, name, config.width, config.height)
        for name in names
    ]
    if mode == "rendered":
        real, calibrated = scene, _miscalibrated(scene, config)
    else:
        real, calibrated = _miscalibrated(scene, config), scene
    return _lenses(real, calibrated, config, mode)


def _miscalibrated(cameras: list, config: VisionConfig) -> list:
    """The real cameras of a rig whose calibration is ``cameras``: each off by the
    configured error, in directions drawn once from the vision seed."""
    rng = np.random.default_rng([config.seed, 29])
    real = []
    for cam in cameras:
        axis, shift = rng.standard_normal(3), rng.standard_normal(3)
        sign = 1.0 if rng.random() < 0.5 else -1.0
        real.append(
            cam.miscalibrated(
                math.radians(config.calibration_deg),
                axis / np.linalg.norm(axis),
                1e-3 * config.calibration_mm * shift / np.linalg.norm(shift),
                1.0 + sign * config.focal_error,
            )
        )
    return real


def _lenses(real: list, model: list, config: VisionConfig, mode: str) -> tuple[list, list]:
    """(real, model) cameras with their lenses: the real ones the configured distortion, the
    model's coefficients off by ``distortion_error`` (sign drawn once per camera from the
    vision seed). Rendered, MuJoCo's images are a pinhole's, so the model holds the error
    alone (the same residual). A lens that folds the image inside its corner is refused."""
    k1, k2 = config.lens_k1, config.lens_k2
    rng = np.random.default_rng([config.seed, 29, 1])
    signs = [1.0 if rng.random() < 0.5 else -1.0 for _ in model]
    lensed_real, lensed_model = [], []
    for cam, calibrated, sign in zip(real, model, signs, strict=True):
        off = 1.0 + sign * config.distortion_error
        if mode == "rendered":
            lensed_real.append(cam)
            lensed_model.append(calibrated.with_lens(k1 * (off - 1.0), k2 * (off - 1.0)))
        else:
            lensed_real.append(cam.with_lens(k1, k2))
            lensed_model.append(calibrated.with_lens(k1 * off, k2 * off))
    for cam in lensed_real + lensed_model:
        if cam.lens_folds():
            raise InvalidParameter(
                f"lens distortion k1={k1:g}, k2={k2:g} (its model {config.distortion_error:g} "
                f"off) folds camera {cam.name}'s image inside its corner: give a milder one"
            )
    return lensed_real, lensed_model
