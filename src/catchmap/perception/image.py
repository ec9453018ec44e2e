"""Image formation: what each camera's 128×128 image holds at an exposure.

This is the one place in perception that reads the ball's true position (with its
compiled form, ``exposure.c``, which forms the same images in C): it draws the
ball's projected disc (supersampled, smeared over the exposure by its motion), over a
background that may hold clutter and a distractor blob, with pixel noise. A frame is
formed lazily: the detector asks for the pixels it reads (the full frame to acquire, a
window to track) and only those are formed and get noise, as on a 1 kHz vision chip
that reads out a region of interest.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from catchmap.perception import native
from catchmap.perception.camera import PinholeCamera


class Frame:
    """One camera's image at one exposure, formed on demand.

    Args:
        width, height: image size [px].
        discs: the ball's projected discs over the exposure, each (u, v, ρ) [px], a
            sequence or an array of shape (n, 3) (empty: the ball is not in view); the
            image holds their mean coverage (motion blur).
        background: the static scene behind the ball, intensities shape (height, width),
            or None for a black one.
        noise: standard deviation of the pixel noise [fraction of full scale].
        rng: the noise generator. supersample: sub-pixel samples per axis.
    """

    def __init__(self, width, height, discs, background, noise, rng, supersample=4) -> None:
        self.width, self.height = width, height
        self.discs = np.asarray(discs, dtype=float).reshape(-1, 3)
        self.background = background
        self.noise, self.rng, self.supersample = noise, rng, supersample

    def _window(self, u0: int, v0: int, u1: int, v1: int) -> tuple[int, int, int, int]:
        """The window [v0, v1) × [u0, u1) clipped to the image: (u0, v0, rows, columns). A
        window wholly outside the image is empty (never a slice that wraps around)."""
        u0, v0 = max(u0, 0), max(v0, 0)
        u1, v1 = max(min(u1, self.width), u0), max(min(v1, self.height), v0)
        return u0, v0, v1 - v0, u1 - u0

    def pixels(self, u0: int, v0: int, u1: int, v1: int) -> np.ndarray:
        """Intensities of the pixels [v0, v1) × [u0, u1), clipped to the image, shape
        (v1 - v0, u1 - u0)."""
        u0, v0, rows, cols = self._window(u0, v0, u1, v1)
        native_args = self._native_args(u0, v0, rows, cols)
        if native_args is not None:
            lib, _, args = native_args
            image = np.empty((rows, cols))
            lib.cm_window(image.ctypes.data, rows, cols, u0, v0, *args)
            return image
        back = self.background
        image = np.zeros((rows, cols)) if back is None else back[v0 : v0 + rows, u0 : u0 + cols]
        image = image.astype(float, copy=True)
        if len(self.discs):
            _add_discs(image, u0, v0, self.discs, self.supersample, 1.0 / len(self.discs))
        if self.noise > 0 and image.size:
            image += self.rng.normal(0.0, self.noise, image.shape)
        return image

    def blob_table(self, u0: int, v0: int, u1: int, v1: int, threshold: float):
        """The compiled look at a window: its pixels as :meth:`pixels` forms them, then
        their blobs as :func:`catchmap.perception.detector.find_blobs` finds them, a flat
        list of six numbers per blob, the first four (u, v, area, fill) [px, px, px, -];
        None where there is no compiled path (no noise is drawn then: use :meth:`pixels`
        and ``find_blobs``)."""
        u0, v0, rows, cols = self._window(u0, v0, u1, v1)
        native_args = self._native_args(u0, v0, rows, cols)
        if native_args is None:
            return None
        lib, buffers, args = native_args
        n = lib.cm_window_blobs(
            buffers.image_at,
            rows,
            cols,
            u0,
            v0,
            *args,
            threshold,
            buffers.work_at,
            buffers.out_at,
        )
        return buffers.out[: 6 * n].tolist()

    def _native_args(self, u0: int, v0: int, rows: int, cols: int):
        """(library, scratch buffers, cm_window's arguments after the window) for the
        compiled path, the noise drawn into the scratch from the same stream as
        :meth:`pixels` draws it; None without one, for a background it cannot read, or for
        discs or supersampling beyond its bounds."""
        lib = native.library()
        back, discs, s = self.background, self.discs, self.supersample
        n = len(discs)
        if lib is None or not _plain(back) or s > 16 or (n and max(discs[:, 2].tolist()) > 126):
            return None  # (MAX_SUPERSAMPLE, MAX_BOX in vision.c)
        buffers, stride = native.buffers(rows * cols), 0
        if back is not None:
            stride = back.shape[1]
            back = native.address(back) + 8 * (v0 * stride + u0)
        noise = None
        if self.noise > 0 and rows * cols:
            self.rng.standard_normal(out=buffers.noise)  # normal(0, σ) is 0 + σ z of these
            noise = buffers.noise_at
        disc_data = None
        if n and n <= len(buffers.discs):
            buffers.discs[:n] = discs
            disc_data = buffers.discs_at
        elif n:
            disc_data = discs.ctypes.data
        return lib, buffers, (back, stride, disc_data, n, s, self.noise, noise)


def _plain(background) -> bool:
    """Whether the compiled path can read a background: none, or C-ordered float64 2-D."""
    return background is None or (
        background.dtype == np.float64 and background.ndim == 2 and background.flags.c_contiguous
    )


def _add_disc(image, u0, v0, u, v, rho, supersample, weight) -> None:
    """Add ``weight`` times a disc's coverage (centre (u, v), radius ρ [px]) in place."""
    _add_discs(image, u0, v0, [(u, v, rho)], supersample, weight)


def _add_discs(image, u0, v0, discs, supersample, weight) -> None:
    """Add ``weight`` times each disc's coverage (discs: (u, v, ρ) [px]) in place, in turn.

    A disc's coverage of a pixel is the share of its s × s sub-pixel samples inside it, the
    samples counted over the disc's bounding box (one pixel of margin) clipped to the
    image. All discs are tested in one array, each box padded to the largest (no sample of
    the padding is inside its disc); the samples are counted per pixel by products with
    0/1 matrices, exact for counts this small."""
    rows, cols = image.shape
    boxes = []
    for u, v, rho in discs:
        a0 = max(math.floor(u - rho) - 1, u0)
        b0 = max(math.floor(v - rho) - 1, v0)
        a1 = min(math.ceil(u + rho) + 1, u0 + cols)
        b1 = min(math.ceil(v + rho) + 1, v0 + rows)
        if a1 > a0 and b1 > b0:
            boxes.append((a0, b0, a1, b1, u, v, rho**2))
    if not boxes:
        return
    s = supersample
    box = np.array(boxes)
    width = max(a1 - a0 for a0, _, a1, *_ in boxes)
    height = max(b1 - b0 for _, b0, _, b1, *_ in boxes)
    du2 = (box[:, 0:1] + _samples(width, s) - box[:, 4:5]) ** 2
    dv2 = (box[:, 1:2] + _samples(height, s) - box[:, 5:6]) ** 2
    inside = (du2[:, None, :] + dv2[:, :, None]) <= box[:, 6, None, None]
    cover = (_block_sum(height, s) @ inside @ _block_sum(width, s).T) / (s * s)
    for k, (a0, b0, a1, b1, *_) in enumerate(boxes):
        block = cover[k, : b1 - b0, : a1 - a0]
        image[b0 - v0 : b1 - v0, a0 - u0 : a1 - u0] += weight * block


@functools.cache
def _samples(n: int, s: int) -> np.ndarray:
    """Sub-pixel sample offsets (i + (j + 1/2) / s) over n pixels, shape (n s,)."""
    return (np.arange(n)[:, None] + (np.arange(s) + 0.5) / s).ravel()


@functools.cache
def _block_sum(n: int, s: int) -> np.ndarray:
    """The 0/1 matrix that sums each pixel's s samples, shape (n, n s)."""
    return np.repeat(np.eye(n), s, axis=1)


def projected_disc(camera: PinholeCamera, p_ball: np.ndarray, radius: float):
    """(u, v, ρ) [px] of a ball's image, or None behind the camera (or outside its lens's
    field). Through a lens that
    distorts (``camera.k1, k2``) the disc is the pinhole's moved to where the lens puts its
    centre and scaled by the lens's scale there, r_d / r: its centroid is the distorted
    centre to second order in ρ (≲ 0.01 px at these discs)."""
    uv, depth = camera.project(p_ball)
    if depth <= radius:
        return None
    rho = camera.f * radius / np.sqrt(max(depth * depth - radius * radius, 1e-12))
    u, v, scale = camera.distort(float(uv[0]), float(uv[1]))
    if scale <= 0.0:
        return None  # past the lens's fold: outside its field
    return (u, v, float(rho) * scale)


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
