"""The default lens's figures (docs/world.md, "Realistic sensing"): how far it moves a
point at the images' corners, what the calibration's imperfect model leaves there, and
how much correcting the lens magnifies a centroid's error (the singular values of the
correction's Jacobian, by central differences). Each camera of the default scene, the
default VisionConfig.

Run: python scripts/experiments/lens_residual.py
"""

import numpy as np

from catchmap.perception.stereo import StereoVision, VisionConfig
from catchmap.sim.simulation import Simulation


def main() -> None:
    config = VisionConfig()
    vision = StereoVision(Simulation(), config)
    print(
        f"lens k1 {config.lens_k1:g}, k2 {config.lens_k2:g}, model {config.distortion_error:g} off"
    )
    for real, model in zip(vision.real_cameras, vision.cameras, strict=True):
        corner = np.array([0.5, 0.5])  # the image's own corner (a lensed point)
        ideal = real.undistort(corner)  # the pinhole's point the lens images there
        shift = np.linalg.norm(corner - ideal)
        left = np.linalg.norm(model.undistort(corner) - ideal)
        pinhole_corner = np.array([real.width - 0.5, 0.5])
        imaged = np.array(real.distort(*pinhole_corner)[:2])
        moved = np.linalg.norm(imaged - pinhole_corner)
        left_there = np.linalg.norm(model.undistort(imaged) - pinhole_corner)
        h = 1e-4
        jac = np.column_stack(
            [(model.undistort(corner + h * e) - model.undistort(corner - h * e)) / (2 * h)
             for e in np.eye(2)]
        )  # fmt: skip
        gains = np.linalg.svd(jac, compute_uv=False)
        print(
            f"{real.name}: the pinhole's corner moved {moved:.2f} px, the image's corner "
            f"{shift:.2f} px from its pinhole point; the model leaves {left:.2f} px at the "
            f"image's corner, {left_there:.2f} px at the pinhole's; correcting magnifies a "
            f"centroid's error there {gains[0]:.2f}x / {gains[1]:.2f}x"
        )


if __name__ == "__main__":
    main()
