"""Offscreen pictures of the scene with MuJoCo's renderer, and PNG files written whole."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from catchmap.errors import CatchmapError
from catchmap.files import write_atomic


def _renderer(model, width: int, height: int):
    """MuJoCo's offscreen renderer, or a one-line error saying how to get one."""
    import mujoco

    try:
        return mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:
        backend = os.environ.get("MUJOCO_GL", "glfw (default)")
        raise CatchmapError(
            f"offscreen rendering failed with MUJOCO_GL={backend} ({exc}); set MUJOCO_GL=egl, "
            "or MUJOCO_GL=osmesa with libosmesa6 installed, before starting Python"
        ) from None


def render_view(
    model,
    data,
    camera: str,
    width: int = 640,
    height: int = 480,
    trail_world: np.ndarray | None = None,
    trail_radius: float = 0.012,
    markers_world: np.ndarray | None = None,
) -> np.ndarray:
    """An RGB image (height, width, 3) of the scene from a named camera.

    Args:
        trail_world: points [m], shape (k, 3), drawn as small spheres (e.g. a ball's flight).
        markers_world: points [m], shape (j, 3), drawn as larger green spheres (aim points).
    """
    import mujoco

    with _renderer(model, width, height) as renderer:
        renderer.update_scene(data, camera=camera)
        scene = renderer.scene

        def add_sphere(pos, radius, rgba):
            if scene.ngeom >= scene.maxgeom:
                return
            mujoco.mjv_initGeom(
                scene.geoms[scene.ngeom],
                mujoco.mjtGeom.mjGEOM_SPHERE,
                np.array([radius, 0.0, 0.0]),
                np.asarray(pos, float),
                np.eye(3).ravel(),
                np.asarray(rgba, np.float32),
            )
            scene.ngeom += 1

        for p in [] if trail_world is None else trail_world:
            add_sphere(p, trail_radius, (1.0, 0.55, 0.1, 0.6))
        for p in [] if markers_world is None else markers_world:
            add_sphere(p, 0.025, (0.1, 0.85, 0.3, 0.9))
        return renderer.render().copy()


def save_png(path: Path, image: np.ndarray) -> None:
    """Write an RGB image as PNG atomically: a failure leaves no partial file behind."""
    import matplotlib.image as mpimg

    buffer = io.BytesIO()
    mpimg.imsave(buffer, image, format="png")
    write_atomic(path, buffer.getvalue())


def render_strip(
    model,
    qpos_frames: list[np.ndarray],
    cameras: tuple[str, ...],
    width: int = 320,
    height: int = 240,
    columns: int = 6,
) -> np.ndarray:
    """Frames of recorded states in time order, ``columns`` to a row, the rows of each camera
    below those of the one before: an RGB image."""
    import mujoco

    data = mujoco.MjData(model)
    rows = []
    blank = np.full((height, width, 3), 255, dtype=np.uint8)
    with _renderer(model, width, height) as renderer:
        for camera in cameras:
            images = []
            for qpos in qpos_frames:
                data.qpos[:] = qpos
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera=camera)
                images.append(renderer.render().copy())
            images += [blank] * (-len(images) % columns)
            for k in range(0, len(images), columns):
                rows.append(np.concatenate(images[k : k + columns], axis=1))
    return np.concatenate(rows, axis=0)
