"""Stereo triangulation: linear DLT, refined by Gauss-Newton on the reprojection error.

The compiled path (:mod:`catchmap.perception.native`) takes the DLT's least-squares point
with the last homogeneous coordinate 1 and solves each step's normal equations: the same
refined point to rounding."""

from __future__ import annotations

import numpy as np

from catchmap.perception import native
from catchmap.perception.camera import PinholeCamera


def triangulate(cameras: list[PinholeCamera], uvs: list[np.ndarray], refine: int = 5):
    """The world point seen at pixel coordinates ``uvs`` by ``cameras`` (two or more):
    linear DLT, then Gauss-Newton on the reprojection error. Returns (point [m], RMS
    reprojection error [px])."""
    lib = native.library()
    if lib is not None:
        packed = np.concatenate([cam.packed for cam in cameras])
        flat = np.array(uvs, dtype=float).ravel()
        p = np.empty(3)
        rms = lib.cm_triangulate(
            packed.ctypes.data, flat.ctypes.data, len(cameras), refine, p.ctypes.data
        )
        return p, float(rms)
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
            proj, J = _projection_jacobian(cam, p)
            residuals.append(proj - uv)
            jac.append(J)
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


def point_covariance(cameras: list[PinholeCamera], p: np.ndarray, sigma_px: float) -> np.ndarray:
    """The covariance [m²] of a point triangulated at ``p`` from centroids with independent
    errors of ``sigma_px`` pixels in u and v of the lens's image, to first order:
    σ² (JᵀJ)⁻¹, J the stacked Jacobians of each camera's lensed pixel at ``p`` (the lens's
    at the pinhole's projection times it), shape (3, 3). Two cameras facing each other see
    depth along their baseline poorly: this says how poorly, axis by axis. NaN where the
    geometry is degenerate."""
    p = np.ascontiguousarray(p, dtype=float)
    lib = native.library()
    if lib is not None:
        packed = np.concatenate([cam.packed for cam in cameras])
        cov = np.empty((3, 3))
        ok = lib.cm_point_covariance(
            packed.ctypes.data, len(cameras), p.ctypes.data, sigma_px, cov.ctypes.data
        )
        return cov if ok else np.full((3, 3), np.nan)
    J = np.vstack([_lensed_jacobian(cam, p) for cam in cameras])
    H = J.T @ J
    if not np.linalg.det(H) > 0:
        return np.full((3, 3), np.nan)
    cov = sigma_px**2 * np.linalg.inv(H)
    return 0.5 * (cov + cov.T)


def _lensed_jacobian(cam: PinholeCamera, p: np.ndarray) -> np.ndarray:
    """The Jacobian of camera ``cam``'s lensed pixel of ``p`` with respect to the world
    point, shape (2, 3)."""
    uv, J = _projection_jacobian(cam, p)
    if cam.k1 == 0.0 and cam.k2 == 0.0:
        return J
    return cam.lens_jacobian(float(uv[0]), float(uv[1])) @ J


def _projection_jacobian(cam: PinholeCamera, p: np.ndarray):
    """Camera ``cam``'s pixel coordinates (u, v) of ``p`` and their Jacobian with respect
    to the world point, shape (2, 3)."""
    x = cam.R @ (p - cam.c)
    proj = np.array([cam.cx + cam.f * x[0] / x[2], cam.cy + cam.f * x[1] / x[2]])
    dproj_dx = cam.f / x[2] * np.array([[1, 0, -x[0] / x[2]], [0, 1, -x[1] / x[2]]])
    return proj, dproj_dx @ cam.R
