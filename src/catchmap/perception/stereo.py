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
from catchmap.perception.camera import PinholeCamera
from catchmap.perception.image import disc_image, image_moments_centroid
from catchmap.perception.triangulation import triangulate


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
        sim: the :class:`catchmap.sim.simulation.Simulation`.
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
        self.ball_geom = sim.model.geom("ball").id
        self.queue: deque[Measurement] = deque()
        self._period = 1.0 / config.rate_hz
        self._next_exposure = 0.0
        self._renderer = None
        if mode == "rendered":
            from catchmap.sim.render import _renderer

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
            cam, p, self.sim.ball.radius, self.config.supersample, self.rng, self.config.pixel_noise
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
        return hit >= 0 and int(geom[0]) != self.ball_geom and hit < distance - self.sim.ball.radius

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
