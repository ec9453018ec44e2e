"""Derive the `highspeed` profile's velocity limits from the catch requirement.

At the catch the mapping equals inverse kinematics, so the joint velocity there is
J_F^-1 v_ball whatever the free terms are (DESIGN §1). This prints its percentiles over
seeded throws of the paper scenario. Run: python scripts/experiments/derive_highspeed_profile.py
"""

import numpy as np

from catchmap.arm.robot import Robot
from catchmap.ball.flight import crossing_of_plane_x, integrate_flight
from catchmap.ball.scenarios import DEFAULT_SCENARIO, generate_throws

MAPPED = [0, 1, 3]  # J1, J2, J4; J3 is held at 0 in the default mapping


def main(n: int = 2000, seed: int = 12345) -> None:
    robot = Robot()
    throws = generate_throws(n, seed=seed, robot=robot)
    p0 = np.array([t.p_world[0] for t in throws])
    v0 = np.array([t.v_release for t in throws])
    aim = np.array([t.p_aim for t in throws])
    t, ps, vs = integrate_flight(p0, v0, 0.8)
    t_cross, _ = crossing_of_plane_x(t, ps, vs, aim[:, 0])
    qd = []
    for k in range(n):
        _, _, v = integrate_flight(p0[k], v0[k], t_cross[k], dt_s=t_cross[k] / 200, substeps=1)
        pose = _aim_pose(robot, aim[k])
        J = robot.catch_jacobian(pose)[:, MAPPED]
        qd.append(np.linalg.solve(J, v[-1]))
    qd = np.abs(np.array(qd))
    speed = np.linalg.norm(v0, axis=1)
    print(f"{n} throws, release speed {speed.min():.2f}-{speed.max():.2f} m/s")
    for pct in (50, 95, 99, 99.9, 100):
        print(
            f"|qd| at the catch, {pct:5.1f}th percentile [rad/s] (J1, J2, J4):",
            np.round(np.percentile(qd, pct, axis=0), 2),
        )


def _aim_pose(robot: Robot, p_aim: np.ndarray) -> np.ndarray:
    """The pose (q1, q2, 0, q_alpha) whose catch point is p_aim (Newton from the centre)."""
    q = np.array([0.0, 0.5, 0.0, DEFAULT_SCENARIO.q_alpha])
    for _ in range(30):
        err = p_aim - robot.catch_position(q)
        if np.linalg.norm(err) < 1e-12:
            break
        J = robot.catch_jacobian(q)[:, [0, 1]]
        q[[0, 1]] += np.linalg.lstsq(J, err, rcond=None)[0]
    return q


if __name__ == "__main__":
    main()
