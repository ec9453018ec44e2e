"""The detector's centroid error [px], for ``VisionConfig.centroid_sigma_px``.

Two measures on throws of their own seed (not the benchmark card's): each camera's centroid
against the true ball projected at the middle of the exposure (a calibration target whose
position is known, as in a lab), and, from the cameras alone, the triangulation residual:
with two cameras four image coordinates fix three, so E[rms²] = σ²/4 and σ = 2 √mean(rms²).
Also the bias of stamping a frame at its end rather than mid-exposure.

Run: python scripts/experiments/calibrate_centroid.py [--n 6] [--seed 5] [--fps 1000]
"""

import argparse
import zlib

import numpy as np


def main() -> None:
    from catchmap.ball.scenarios import generate_throws
    from catchmap.control.types import JointState
    from catchmap.evaluation.episode import build_rig
    from catchmap.perception.stereo import VisionConfig

    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=6)
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--fps", type=float, default=1000.0)
    args = parser.parse_args()
    rig = build_rig(vision="stereo", vision_config=VisionConfig(rate_hz=args.fps))
    vision, sim, controller = rig.sensor.vision, rig.sim, rig.controller
    exposure = vision.config.exposure_s
    errors, at_end, rms = [[], []], [[], []], []
    for throw in generate_throws(args.n, seed=args.seed):
        controller.reset()
        sim.reset(rig.q_start, throw)
        rig.sensor.reset(seed=zlib.crc32(throw.name.encode()))
        frames = {}
        while sim.data.time < 0.25:
            t = float(sim.data.time)
            q, qd = sim.arm_state()
            frames[round(t * 1e6)] = (sim.ball_position(), sim.ball_velocity())
            for m in vision.update(t):
                rig.sensor.estimator.update(m.t_s, m.p, m.cov)
                p, v = frames[round((m.t_s + vision._mid_exposure) * 1e6)]
                for k, uv in enumerate(m.uv):
                    if uv is not None:
                        # The detector's own error: against the real camera that formed
                        # the image, its lens undone exactly (not the calibration's model).
                        cam = vision.real_cameras[k]
                        seen = cam.undistort(uv)
                        errors[k].append(seen - cam.project(p - v * exposure / 2)[0])
                        at_end[k].append(seen - cam.project(p)[0])
                if m.p is not None:
                    rms.append(m.rms_px)
            command = controller.step(t, rig.sensor.estimator.state_at(t), JointState(q, qd))
            sim.step(command.tau, command.q_fingers)
    for k in (0, 1):
        e, end = np.array(errors[k]), np.array(at_end[k])
        print(
            f"{vision.names[k]}: {len(e)} centroids, against the ball mid-exposure: mean "
            f"{np.round(e.mean(0), 4)} std {np.round(e.std(0), 4)} px; against the ball at "
            f"the frame's end: mean {np.round(end.mean(0), 4)} px"
        )
    r = np.array(rms)
    print(f"from the triangulation residuals: sigma = {2 * np.sqrt(np.mean(r**2)):.4f} px")


if __name__ == "__main__":
    main()
