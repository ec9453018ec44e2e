"""High-speed stereo vision: pinhole cameras, the ball's image, centroids, triangulation.

Two fixed cameras of the scene, 128×128 pixels at 1 kHz (the CPV system of the paper). In
the fast mode the ball is imaged as its projected disc rasterized to pixels, with pixel
noise and a threshold, and its centroid taken from the image moments; the arm and hand can
occlude it (a ray test in MuJoCo), it can leave the image, and frames can be lost. The
rendered mode takes the centroid from MuJoCo's own segmentation rendering instead, to
validate the fast one. Triangulation is linear (DLT), then refined on the reprojection
error. Measurements arrive ``latency_s`` after their exposure.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from catchmap.errors import InvalidParameter

# MuJoCo's camera looks along its −z with y up; the image's v axis points down.
_MUJOCO_TO_CV = np.diag([1.0, -1.0, -1.0])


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

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8 or self.rate_hz <= 0 or self.latency_s < 0:
            raise InvalidParameter("vision needs images of >= 8 px, a positive rate, latency >= 0")
        if not 0 <= self.frame_loss < 1 or not 0 < self.threshold < 1 or self.pixel_noise < 0:
            raise InvalidParameter("frame_loss in [0, 1), threshold in (0, 1), noise >= 0")


class PinholeCamera:
    """A pinhole camera: world ↔ pixels (u right, v down, origin at the image's corner).

    Args:
        position: camera centre in the world [m], shape (3,).
        rotation: camera axes in the world as MuJoCo gives them (columns x right, y up,
            z backward), shape (3, 3).
        fovy_deg: vertical field of view [deg]. width, height: image size [px].
    """

    def __init__(self, name, position, rotation, fovy_deg, width, height) -> None:
        self.name = name
        self.c = np.asarray(position, dtype=float).copy()
        # World to camera (x right, y down, z forward).
        self.R = _MUJOCO_TO_CV @ np.asarray(rotation, dtype=float).T
        self.f = 0.5 * height / np.tan(np.radians(fovy_deg) / 2)
        self.cx, self.cy = width / 2, height / 2
        self.width, self.height = width, height
        self.K = np.array([[self.f, 0, self.cx], [0, self.f, self.cy], [0, 0, 1.0]])
        self.P = self.K @ np.hstack([self.R, (-self.R @ self.c)[:, None]])

    @classmethod
    def from_scene(cls, model, data, name: str, width: int = 128, height: int = 128):
        """The camera ``name`` of a compiled scene (after a forward pass)."""
        cam = model.camera(name).id
        return cls(
            name,
            data.cam_xpos[cam],
            data.cam_xmat[cam].reshape(3, 3),
            float(model.cam_fovy[cam]),
            width,
            height,
        )

    def project(self, p_world: np.ndarray) -> tuple[np.ndarray, float]:
        """Pixel coordinates (u, v) of a world point, and its depth [m] (<= 0: behind)."""
        x = self.R @ (np.asarray(p_world, dtype=float) - self.c)
        return np.array([self.cx + self.f * x[0] / x[2], self.cy + self.f * x[1] / x[2]]), x[2]

    def ray(self, uv: np.ndarray) -> np.ndarray:
        """Unit direction in the world of the ray through pixel coordinates (u, v)."""
        d = self.R.T @ np.array([(uv[0] - self.cx) / self.f, (uv[1] - self.cy) / self.f, 1.0])
        return d / np.linalg.norm(d)

    def in_image(self, uv: np.ndarray) -> bool:
        return bool(0.0 <= uv[0] < self.width and 0.0 <= uv[1] < self.height)


def image_moments_centroid(image: np.ndarray, threshold: float, origin=(0, 0)):
    """Centroid (u, v) [px] of the pixels above threshold, weighted by intensity (the
    image moments m10/m00, m01/m00), or None if no pixel is above it."""
    mask = image > threshold
    if not mask.any():
        return None
    weights = np.where(mask, image, 0.0)
    rows, cols = np.indices(image.shape)
    m00 = weights.sum()
    u = (weights * (cols + 0.5)).sum() / m00 + origin[0]
    v = (weights * (rows + 0.5)).sum() / m00 + origin[1]
    return np.array([u, v])


def disc_image(
    camera: PinholeCamera,
    p_ball: np.ndarray,
    radius: float,
    supersample: int,
    rng: np.random.Generator | None,
    noise: float,
):
    """The ball's projected disc rasterized around it: (patch, (u0, v0)) or None if it is
    behind the camera or entirely outside the image."""
    uv, depth = camera.project(p_ball)
    if depth <= radius:
        return None
    rho = camera.f * radius / np.sqrt(max(depth**2 - radius**2, 1e-12))
    u0 = max(int(np.floor(uv[0] - rho)) - 2, 0)
    v0 = max(int(np.floor(uv[1] - rho)) - 2, 0)
    u1 = min(int(np.ceil(uv[0] + rho)) + 2, camera.width)
    v1 = min(int(np.ceil(uv[1] + rho)) + 2, camera.height)
    if u1 <= u0 or v1 <= v0:
        return None
    s = supersample
    offsets = (np.arange(s) + 0.5) / s
    us = u0 + (np.arange(u1 - u0)[:, None] + offsets[None, :]).ravel()
    vs = v0 + (np.arange(v1 - v0)[:, None] + offsets[None, :]).ravel()
    inside = ((us[None, :] - uv[0]) ** 2 + (vs[:, None] - uv[1]) ** 2) <= rho**2
    patch = inside.reshape(v1 - v0, s, u1 - u0, s).mean(axis=(1, 3))
    if rng is not None and noise > 0:
        patch = patch + rng.normal(0.0, noise, patch.shape)
    return patch, (u0, v0)


def triangulate(cameras: list[PinholeCamera], uvs: list[np.ndarray], refine: int = 5):
    """The world point seen at pixel coordinates ``uvs`` by ``cameras`` (two or more):
    linear DLT, then Gauss-Newton on the reprojection error. Returns (point [m], RMS
    reprojection error [px])."""
    rows = []
    for cam, uv in zip(cameras, uvs, strict=True):
        rows.append(uv[0] * cam.P[2] - cam.P[0])
        rows.append(uv[1] * cam.P[2] - cam.P[1])
    _, _, vt = np.linalg.svd(np.array(rows))
    X = vt[-1]
    p = X[:3] / X[3]
    for _ in range(refine):
        residuals, jac = [], []
        for cam, uv in zip(cameras, uvs, strict=True):
            x = cam.R @ (p - cam.c)
            proj = np.array([cam.cx + cam.f * x[0] / x[2], cam.cy + cam.f * x[1] / x[2]])
            dproj_dx = cam.f / x[2] * np.array([[1, 0, -x[0] / x[2]], [0, 1, -x[1] / x[2]]])
            residuals.append(proj - uv)
            jac.append(dproj_dx @ cam.R)
        r, J = np.concatenate(residuals), np.vstack(jac)
        step = np.linalg.lstsq(J, -r, rcond=None)[0]
        p = p + step
        if np.linalg.norm(step) < 1e-12:
            break
    rms = float(
        np.sqrt(
            np.mean(
                np.concatenate(
                    [cam.project(p)[0] - uv for cam, uv in zip(cameras, uvs, strict=True)]
                )
                ** 2
            )
        )
    )
    return p, rms


@dataclass(frozen=True)
class Measurement:
    """A triangulated ball position from the frames exposed at ``t_s`` [s]; ``available_s``
    is when the pipeline delivers it. ``uv`` holds each camera's centroid (None: not seen)."""

    t_s: float
    available_s: float
    p: np.ndarray | None
    uv: tuple
    rms_px: float


class StereoVision:
    """The two cameras of the scene looking at the simulated ball.

    Args:
        sim: the :class:`catchmap.sim.Simulation`.
        config: the vision system. mode: ``stereo`` (fast rasterized disc) or ``rendered``
        (MuJoCo segmentation frames). cameras: camera names in the scene.
    """

    def __init__(
        self,
        sim,
        config: VisionConfig = VisionConfig(),
        mode: str = "stereo",
        cameras: tuple[str, ...] = ("cam_left", "cam_right"),
    ) -> None:
        import mujoco

        if mode not in ("stereo", "rendered"):
            raise InvalidParameter(f"vision mode must be stereo or rendered, got {mode!r}")
        self.sim, self.config, self.mode = sim, config, mode
        mujoco.mj_forward(sim.model, sim.data)
        self.cameras = [
            PinholeCamera.from_scene(sim.model, sim.data, name, config.width, config.height)
            for name in cameras
        ]
        self.names = cameras
        self.rng = np.random.default_rng(config.seed)
        self.radius = sim.ball.radius
        self.ball_geom = sim.model.geom("ball").id
        self.queue: deque[Measurement] = deque()
        self._period = 1.0 / config.rate_hz
        self._next_exposure = 0.0
        self._renderer = None
        if mode == "rendered":
            from catchmap.render import _renderer

            self._renderer = _renderer(sim.model, config.width, config.height)
            self._renderer.enable_segmentation_rendering()

    def reset(self, seed: int | None = None) -> None:
        self.queue.clear()
        self._next_exposure = float(self.sim.data.time)
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def centroid(self, k: int):
        """Camera k's ball centroid in the current simulation state, or None."""
        if self.mode == "rendered":
            return self._rendered_centroid(k)
        cam = self.cameras[k]
        p = self.sim.ball_position()
        if self._occluded(cam, p):
            return None
        image = disc_image(
            cam, p, self.radius, self.config.supersample, self.rng, self.config.pixel_noise
        )
        if image is None:
            return None
        uv = image_moments_centroid(image[0], self.config.threshold, image[1])
        return uv if uv is not None and cam.in_image(uv) else None

    def _occluded(self, cam: PinholeCamera, p: np.ndarray) -> bool:
        import mujoco

        direction = p - cam.c
        distance = np.linalg.norm(direction)
        geom = np.array([-1], dtype=np.int32)
        hit = mujoco.mj_ray(
            self.sim.model, self.sim.data, cam.c, direction / distance, None, 1, -1, geom
        )
        return hit >= 0 and int(geom[0]) != self.ball_geom and hit < distance - self.radius

    def _rendered_centroid(self, k: int):
        self._renderer.update_scene(self.sim.data, camera=self.names[k])
        seg = self._renderer.render()
        import mujoco

        mask = (seg[:, :, 0] == self.ball_geom) & (seg[:, :, 1] == int(mujoco.mjtObj.mjOBJ_GEOM))
        return image_moments_centroid(mask.astype(float), 0.5)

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
        uvs = []
        for k in range(len(self.cameras)):
            lost = self.config.frame_loss > 0 and self.rng.random() < self.config.frame_loss
            uvs.append(None if lost else self.centroid(k))
        seen = [(c, uv) for c, uv in zip(self.cameras, uvs, strict=True) if uv is not None]
        p, rms = (None, float("nan"))
        if len(seen) >= 2:
            p, rms = triangulate([c for c, _ in seen], [uv for _, uv in seen])
        self.queue.append(Measurement(time_s, time_s + self.config.latency_s, p, tuple(uvs), rms))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
