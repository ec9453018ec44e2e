"""A pinhole camera of the scene: world points to pixels and pixels to rays, and its lens's
radial distortion (Brown's model, OpenCV's k1, k2)."""

from __future__ import annotations

import math

import numpy as np

# Newton steps of the radial inverse in `undistort` (a fixed count: bounded time; from
# r = r_d it converges monotonically on a lens without an inflection before the fold,
# within 1e-6 px over the image for lenses away from a fold, 4e-4 px near one).
UNDISTORT_STEPS = 10


def _fold_r2(k1: float, k2: float) -> float:
    """r² where the radial map r (1 + k1 r² + k2 r⁴) first stops increasing: the least
    positive root t of 1 + 3 k1 t + 5 k2 t² (inf: it never does)."""
    if k2 == 0.0:
        return -1.0 / (3.0 * k1) if k1 < 0.0 else math.inf
    disc = 9.0 * k1 * k1 - 20.0 * k2
    if disc < 0.0:
        return math.inf  # 1 + 3 k1 t + 5 k2 t² has no real root: never folds
    d = -3.0 * k1 + math.sqrt(disc)  # the least positive root is 2 / d, as 1 / t solves
    return 2.0 / d if d > 0.0 else math.inf  # t² + 3 k1 t + 5 k2 = 0 in 1 / t


# MuJoCo's camera looks along its −z with y up; the image's v axis points down.
_MUJOCO_TO_CV = np.diag([1.0, -1.0, -1.0])


class PinholeCamera:
    """A pinhole camera: world ↔ pixels (u right, v down, origin at the image's corner).

    Args:
        position: camera centre in the world [m], shape (3,).
        rotation: camera axes in the world as MuJoCo gives them (columns x right, y up,
            z backward), shape (3, 3).
        fovy_deg: vertical field of view [deg]. width, height: image size [px].

    ``k1, k2``: the lens's radial distortion, a normalized image point x going to
    x (1 + k1 r² + k2 r⁴), r = |x| (0, 0: a pinhole; set by :meth:`with_lens`). The pixel
    map :meth:`project` is the pinhole's; :meth:`distort` and :meth:`undistort` go between
    it and the lens's image.
    """

    def __init__(self, name, position, rotation, fovy_deg, width, height) -> None:
        self.name = name
        self.cx, self.cy = width / 2, height / 2
        self.width, self.height = width, height
        # World to camera (x right, y down, z forward).
        R = _MUJOCO_TO_CV @ np.asarray(rotation, dtype=float).T
        self.k1 = self.k2 = 0.0
        self.fold_r2 = math.inf
        self._place(
            R, np.asarray(position, dtype=float), 0.5 * height / np.tan(np.radians(fovy_deg) / 2)
        )

    def _place(self, R: np.ndarray, c: np.ndarray, f: float) -> None:
        """The camera's pose (world to camera rotation, centre) and focal length [px]."""
        self.R, self.c, self.f = R.copy(), c.copy(), float(f)
        self.K = np.array([[self.f, 0, self.cx], [0, self.f, self.cy], [0, 0, 1.0]])
        self.P = self.K @ np.hstack([self.R, (-self.R @ self.c)[:, None]])
        # P, R, c, f, cx, cy, k1, k2, fold_r2 in one array, as the compiled code reads a
        # camera.
        lens = [self.f, self.cx, self.cy, self.k1, self.k2, self.fold_r2]
        self.packed = np.concatenate([self.P.ravel(), self.R.ravel(), self.c, lens])

    def with_lens(self, k1: float, k2: float) -> PinholeCamera:
        """This camera with the radial distortion ``k1, k2`` (see the class)."""
        import copy

        lens = copy.copy(self)
        lens.k1, lens.k2 = float(k1), float(k2)
        lens.fold_r2 = _fold_r2(lens.k1, lens.k2)
        lens._place(self.R, self.c, self.f)
        return lens

    def lens_folds(self) -> bool:
        """Whether the lens's radial map stops increasing (at r² = ``fold_r2``) before it
        has covered the image's corner (the image would then hold points no ray reaches).
        Points past the fold are outside the lens's field: :meth:`distort` draws none."""
        if math.isinf(self.fold_r2):
            return False
        corner = math.hypot(self.width / 2, self.height / 2) / self.f
        t = self.fold_r2
        return math.sqrt(t) * (1.0 + t * (self.k1 + t * self.k2)) <= corner

    def _radial(self, u: float, v: float) -> tuple[float, float, float, float]:
        """The normalized point (x, y) of pixel (u, v), its r², and the lens's scale
        1 + k1 r² + k2 r⁴ there."""
        x, y = (u - self.cx) / self.f, (v - self.cy) / self.f
        r2 = x * x + y * y
        return x, y, r2, 1.0 + r2 * (self.k1 + r2 * self.k2)

    def distort(self, u: float, v: float) -> tuple[float, float, float]:
        """The lens's image (u, v) [px] of the pinhole's pixel (u, v), and the lens's scale
        there, r_d / r (1 on a pinhole; 0 past the lens's fold: not imaged)."""
        if self.k1 == 0.0 and self.k2 == 0.0:
            return u, v, 1.0
        x, y, r2, s = self._radial(u, v)
        if r2 > self.fold_r2:
            return u, v, 0.0
        return self.cx + self.f * (x * s), self.cy + self.f * (y * s), s

    def lens_jacobian(self, u: float, v: float) -> np.ndarray:
        """d(lens's image)/d(pinhole's pixel) at the pinhole's pixel (u, v), shape (2, 2):
        s I + (2 k1 + 4 k2 r²) x xᵀ on the normalized point x (the identity on a pinhole)."""
        if self.k1 == 0.0 and self.k2 == 0.0:
            return np.eye(2)
        x, y, r2, s = self._radial(u, v)
        ds = 2.0 * self.k1 + 4.0 * self.k2 * r2
        return np.array([[s + ds * x * x, ds * x * y], [ds * x * y, s + ds * y * y]])

    def scale_at_image(self, uv) -> float:
        """The lens's scale r_d / r at the lens's image point ``uv`` (1 on a pinhole)."""
        if self.k1 == 0.0 and self.k2 == 0.0:
            return 1.0
        ideal = self.undistort(uv)
        return self._radial(float(ideal[0]), float(ideal[1]))[3]

    def undistort(self, uv) -> np.ndarray:
        """The pinhole's pixel (u, v) of the lens's image point ``uv``: the radial map's
        inverse by :data:`UNDISTORT_STEPS` Newton steps from r = r_d."""
        u, v = float(uv[0]), float(uv[1])
        if self.k1 == 0.0 and self.k2 == 0.0:
            return np.array([u, v])
        x, y = (u - self.cx) / self.f, (v - self.cy) / self.f
        rd = math.sqrt(x * x + y * y)
        r = rd
        for _ in range(UNDISTORT_STEPS):
            r2 = r * r
            g = r * (1.0 + r2 * (self.k1 + r2 * self.k2)) - rd
            r = r - g / (1.0 + r2 * (3.0 * self.k1 + 5.0 * self.k2 * r2))
        s = r / rd if rd > 0.0 else 1.0
        return np.array([self.cx + self.f * (x * s), self.cy + self.f * (y * s)])

    def miscalibrated(
        self, turn_rad: float, axis: np.ndarray, shift_m: np.ndarray, focal_scale: float
    ) -> PinholeCamera:
        """The real camera when this one is its calibration: turned by ``turn_rad`` about
        the unit ``axis`` (world frame), its centre moved by ``shift_m`` [m], its focal
        length times ``focal_scale``."""
        import copy

        k = np.asarray(axis, dtype=float)
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        turn = np.eye(3) + np.sin(turn_rad) * K + (1 - np.cos(turn_rad)) * K @ K
        real = copy.copy(self)
        real._place(self.R @ turn.T, self.c + np.asarray(shift_m), self.f * focal_scale)
        return real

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
