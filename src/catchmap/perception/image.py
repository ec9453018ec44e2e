"""Image formation and detection: the ball's disc rasterized with noise, centroids by image
moments."""

from __future__ import annotations

import numpy as np

from catchmap.perception.camera import PinholeCamera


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
