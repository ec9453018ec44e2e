"""Finding the ball in images alone: full-frame acquisition, a self-window to track it,
reacquisition when it is lost. The detector sees frames and its own past, nothing else."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from catchmap.perception import native


@dataclass(frozen=True)
class Blob:
    """A connected set of pixels above the threshold: its intensity-weighted centroid
    (u, v) [px], its area [px] and how much of its bounding box it fills [-]."""

    uv: np.ndarray
    area: int
    fill: float


# A ball's image fills at least this share of its bounding box (a disc fills π/4) [-].
MIN_FILL = 0.3


def find_blobs(image: np.ndarray, threshold: float, origin=(0, 0)) -> list[Blob]:
    """Connected components of the pixels above threshold, with their image moments.

    Only the bounding box of those pixels is labelled (its components are the image's, in
    the same raster order) and only they are summed, in raster order, by ``np.bincount``
    (as ``scipy.ndimage.sum`` does): the same numbers as over the whole image."""
    lib = native.library()
    if lib is not None:
        return _find_blobs_native(lib, image, threshold, origin)
    from scipy import ndimage

    rows, cols = np.nonzero(image > threshold)
    if not rows.size:
        return []
    r0, c0 = int(rows[0]), int(cols.min())
    mask = np.zeros((int(rows[-1]) + 1 - r0, int(cols.max()) + 1 - c0), dtype=bool)
    mask[rows - r0, cols - c0] = True
    labels, _ = ndimage.label(mask)
    label = labels[rows - r0, cols - c0]
    weights = image[rows, cols]
    m00 = np.bincount(label, weights)[1:]
    mu = np.bincount(label, weights * (cols + 0.5))[1:] / m00 + origin[0]
    mv = np.bincount(label, weights * (rows + 0.5))[1:] / m00 + origin[1]
    area = np.bincount(label)[1:]
    blobs = []
    for k, box in enumerate(ndimage.find_objects(labels)):
        box_area = (box[0].stop - box[0].start) * (box[1].stop - box[1].start)
        blobs.append(Blob(np.array([mu[k], mv[k]]), int(area[k]), float(area[k] / box_area)))
    return blobs


def look(frame, u0: int, v0: int, u1: int, v1: int, threshold: float) -> list[Blob]:
    """The blobs of ``frame``'s window [v0, v1) × [u0, u1) (clipped to the image): its
    compiled look where it has one, else :func:`find_blobs` on its pixels."""
    table = frame.blob_table(u0, v0, u1, v1, threshold) if hasattr(frame, "blob_table") else None
    if table is None:
        return find_blobs(frame.pixels(u0, v0, u1, v1), threshold, (max(u0, 0), max(v0, 0)))
    return [
        Blob(np.array(table[k : k + 2]), int(table[k + 2]), table[k + 3])
        for k in range(0, len(table), 6)
    ]


def _find_blobs_native(lib, image, threshold, origin) -> list[Blob]:
    """:func:`find_blobs` in C: the same components, numbered and summed the same way."""
    image = np.ascontiguousarray(image, dtype=float)
    if not image.size:
        return []
    buffers = native.buffers(image.size)
    rows, cols = image.shape
    n = lib.cm_blobs(
        image.ctypes.data,
        rows,
        cols,
        threshold,
        origin[0],
        origin[1],
        buffers.work_at,
        buffers.out_at,
    )
    found = buffers.out[: 6 * n].reshape(n, 6)
    return [Blob(np.array(b[:2]), int(b[2]), float(b[3])) for b in found.tolist()]


class BallDetector:
    """One camera's ball detector.

    Acquisition searches the full frame for ball-like blobs (compact, not too large) and
    takes one that moved since the previous frame (a static distractor does not); tracking
    reads only a window around the position predicted from its last two centroids; after
    ``lost_frames`` frames without the ball it searches the full frame again.

    Args:
        threshold: binarization level [fraction of full scale].
        window_px: half-size of the tracking window [px].
        lost_frames: frames without the ball before reacquisition.
        max_area_px: larger blobs are not the ball [px].
        frame_period_s: time between frames [s]. The window is sized for a 1 kHz camera;
            at acquisition, the blob of the previous frame that the ball moved from may be
            as much farther away as the frames are farther apart (``window_px`` times the
            period over 1 ms), so that a slow camera's first velocity is not lost.
    """

    def __init__(
        self, threshold=0.5, window_px=8, lost_frames=3, max_area_px=400, frame_period_s=1e-3
    ) -> None:
        self.threshold, self.window_px = threshold, window_px
        self.lost_frames, self.max_area_px = lost_frames, max_area_px
        self.reach_px = window_px * max(1.0, frame_period_s / 1e-3)
        self.reset()

    def reset(self) -> None:
        """Forget the ball: the next frame is searched whole."""
        self.track = None  # last centroid [px]
        self.velocity = np.zeros(2)  # [px/frame]
        self.misses = 0
        self._previous: list[Blob] | None = None

    @property
    def tracking(self) -> bool:
        return self.track is not None

    def detect(self, frame) -> np.ndarray | None:
        """The ball's centroid (u, v) [px] in this frame, or None."""
        if self.track is not None:
            return self._follow(frame)
        return self._acquire(frame)

    def _follow(self, frame):
        predicted = self.track + self.velocity
        w = self.window_px
        u0, v0 = int(np.floor(predicted[0])) - w, int(np.floor(predicted[1])) - w
        near = [
            (distance, b)
            for b in look(frame, u0, v0, u0 + 2 * w + 1, v0 + 2 * w + 1, self.threshold)
            if b.area <= self.max_area_px and (distance := np.linalg.norm(b.uv - predicted)) <= w
        ]
        if near:
            best = min(near, key=lambda db: db[0])[1]
            self.velocity, self.track, self.misses = best.uv - self.track, best.uv, 0
            return best.uv
        self.misses += 1
        if self.misses > self.lost_frames:
            self.reset()
        else:
            self.track = predicted  # coast on the prediction for a few frames
        return None

    def _acquire(self, frame):
        blobs = [
            b
            for b in look(frame, 0, 0, frame.width, frame.height, self.threshold)
            if 1 <= b.area <= self.max_area_px and b.fill >= MIN_FILL
        ]
        previous, self._previous = self._previous, blobs
        if previous is None:
            return None  # one frame cannot tell the ball from a static blob
        moving = [
            (b, min(previous, key=lambda p: np.linalg.norm(p.uv - b.uv), default=None))
            for b in blobs
        ]
        moving = [(b, p) for b, p in moving if p is None or np.linalg.norm(p.uv - b.uv) > 0.05]
        if not moving:
            return None
        best, before = max(moving, key=lambda bp: bp[0].area)
        near_before = before is not None and np.linalg.norm(before.uv - best.uv) <= self.reach_px
        self.velocity = best.uv - before.uv if near_before else np.zeros(2)
        self.track, self.misses = best.uv, 0
        return best.uv
