"""Image formation: what each camera's 128×128 image holds at an exposure.

This is the one place in perception that reads the ball's true position: it draws the
ball's projected disc (supersampled, smeared over the exposure by its motion), over a
background that may hold clutter and a distractor blob, with pixel noise. A frame is
formed lazily: the detector asks for the pixels it reads (the full frame to acquire, a
window to track) and only those are formed and get noise, as on a 1 kHz vision chip
that reads out a region of interest.
"""

from __future__ import annotations

import numpy as np

from catchmap.perception.camera import PinholeCamera


class Frame:
    """One camera's image at one exposure, formed on demand.

    Args:
        width, height: image size [px].
        discs: the ball's projected discs over the exposure, each (u, v, ρ) [px] (empty:
            the ball is not in view); the image holds their mean coverage (motion blur).
        background: the static scene behind the ball, intensities shape (height, width),
            or None for a black one.
        noise: standard deviation of the pixel noise [fraction of full scale].
        rng: the noise generator. supersample: sub-pixel samples per axis.
    """

    def __init__(self, width, height, discs, background, noise, rng, supersample=4) -> None:
        self.width, self.height = width, height
        self.discs, self.background = discs, background
        self.noise, self.rng, self.supersample = noise, rng, supersample

    def pixels(self, u0: int, v0: int, u1: int, v1: int) -> np.ndarray:
        """Intensities of the pixels [v0, v1) × [u0, u1), clipped to the image, shape
        (v1 - v0, u1 - u0)."""
        u0, v0 = max(u0, 0), max(v0, 0)
        u1, v1 = min(u1, self.width), min(v1, self.height)
        shape = (max(v1 - v0, 0), max(u1 - u0, 0))
        image = np.zeros(shape) if self.background is None else self.background[v0:v1, u0:u1]
        image = image.astype(float, copy=True)
        for u, v, rho in self.discs:
            _add_disc(image, u0, v0, u, v, rho, self.supersample, 1.0 / len(self.discs))
        if self.noise > 0 and image.size:
            image += self.rng.normal(0.0, self.noise, image.shape)
        return image


def _add_disc(image, u0, v0, u, v, rho, supersample, weight) -> None:
    """Add ``weight`` times a disc's coverage (centre (u, v), radius ρ [px]) in place."""
    rows, cols = image.shape
    a0, b0 = max(int(np.floor(u - rho)) - 1, u0), max(int(np.floor(v - rho)) - 1, v0)
    a1, b1 = min(int(np.ceil(u + rho)) + 1, u0 + cols), min(int(np.ceil(v + rho)) + 1, v0 + rows)
    if a1 <= a0 or b1 <= b0:
        return
    s = supersample
    offsets = (np.arange(s) + 0.5) / s
    us = a0 + (np.arange(a1 - a0)[:, None] + offsets[None, :]).ravel()
    vs = b0 + (np.arange(b1 - b0)[:, None] + offsets[None, :]).ravel()
    inside = ((us[None, :] - u) ** 2 + (vs[:, None] - v) ** 2) <= rho**2
    cover = inside.reshape(b1 - b0, s, a1 - a0, s).mean(axis=(1, 3))
    image[b0 - v0 : b1 - v0, a0 - u0 : a1 - u0] += weight * cover


def projected_disc(camera: PinholeCamera, p_ball: np.ndarray, radius: float):
    """(u, v, ρ) [px] of a ball's image, or None behind the camera."""
    uv, depth = camera.project(p_ball)
    if depth <= radius:
        return None
    rho = camera.f * radius / np.sqrt(max(depth**2 - radius**2, 1e-12))
    return (float(uv[0]), float(uv[1]), float(rho))


def background(width: int, height: int, clutter: float, distractor: bool, seed: int):
    """A camera's static background: smooth clutter of amplitude ``clutter`` (fraction of
    full scale) and, with ``distractor``, a bright ball-sized blob; None if neither."""
    if clutter <= 0 and not distractor:
        return None
    rng = np.random.default_rng(seed)
    image = np.zeros((height, width))
    if clutter > 0:
        coarse = rng.uniform(0.0, clutter, (height // 8 + 2, width // 8 + 2))
        rows, cols = np.arange(height) / 8.0, np.arange(width) / 8.0
        r0, c0 = rows.astype(int), cols.astype(int)
        fr, fc = (rows - r0)[:, None], (cols - c0)[None, :]
        image += (
            coarse[r0][:, c0] * (1 - fr) * (1 - fc)
            + coarse[r0 + 1][:, c0] * fr * (1 - fc)
            + coarse[r0][:, c0 + 1] * (1 - fr) * fc
            + coarse[r0 + 1][:, c0 + 1] * fr * fc
        )
    if distractor:
        u, v = rng.uniform(0.2, 0.8) * width, rng.uniform(0.2, 0.8) * height
        _add_disc(image, 0, 0, u, v, 2.0, 4, 1.0)
    return image
