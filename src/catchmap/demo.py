"""`catchmap demo`: the default scene and a default throw, simulated and rendered.

Until the catching controller exists the arm holds its ready pose (gravity compensation
plus PD) while the ball flies through the scene past the aim point on the catching surface.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from catchmap.ball import DEFAULT_SCENARIO, generate_throws
from catchmap.errors import CatchmapError
from catchmap.robot import Q_READY, Robot
from catchmap.throw_file import write_throw

# Hold gains of the waiting arm, per joint: [N m/rad], [N m s/rad].
HOLD_KP = np.array([400.0, 600.0, 200.0, 100.0])
HOLD_KD = np.array([40.0, 60.0, 20.0, 10.0])


@dataclass(frozen=True)
class DemoResult:
    """What the demo measured and wrote.

    Attributes:
        throw_name: the throw's label. speed_mps: release speed [m/s].
        p_release, p_aim: release and aim point [m], shape (3,).
        t_aim_s: time from release to the crossing of the catching surface [s].
        drag_miss_m: by how much the same release would miss the aim point without air
            drag [m] (the aim takes drag into account).
        sim_vs_model_m: largest gap between MuJoCo's ball and the flight model before the
            ball first touches anything [m].
        first_contact: what the ball first touched, or "" if nothing.
        feasibility: whether the profile can velocity-match this throw at all (one line).
        warnings: MuJoCo warnings raised (must be empty).
        files: paths written.
    """

    throw_name: str
    speed_mps: float
    p_release: np.ndarray
    p_aim: np.ndarray
    t_aim_s: float
    drag_miss_m: float
    sim_vs_model_m: float
    first_contact: str
    feasibility: str
    warnings: dict
    files: tuple[Path, ...]

    def summary(self) -> str:
        """A few human-readable lines."""
        r, a = self.p_release, self.p_aim
        lines = [
            f"throw {self.throw_name}: released at ({r[0]:.2f}, {r[1]:.2f}, {r[2]:.2f}) m "
            f"at {self.speed_mps:.2f} m/s",
            f"aimed at ({a[0]:.3f}, {a[1]:.3f}, {a[2]:.3f}) m on the catching surface, "
            f"reached after {self.t_aim_s * 1e3:.0f} ms",
            f"air drag matters: without it the same release would miss the aim point by "
            f"{self.drag_miss_m * 1e3:.0f} mm",
            f"MuJoCo ball vs flight model before first contact: "
            f"{self.sim_vs_model_m * 1e3:.3f} mm at most",
            "ball first touched: " + (self.first_contact or "nothing"),
            self.feasibility,
            "MuJoCo warnings: " + (", ".join(self.warnings) if self.warnings else "none"),
        ]
        lines += [f"wrote {p}" for p in self.files]
        return "\n".join(lines)


def run_demo(out_dir: Path, profile: str = "highspeed", seed: int = 0) -> DemoResult:
    """Simulate throw 0 of ``seed`` against the waiting arm; write a picture and the throw."""
    from catchmap.ball import BallParams, crossing_of_plane_x, flight_states, integrate_flight
    from catchmap.mapping import Mapping, catch_feasibility
    from catchmap.render import render_view, save_png
    from catchmap.sim import Simulation

    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CatchmapError(f"cannot create output folder {out_dir}: {exc.strerror}") from None
    robot = Robot(profile)
    throw = generate_throws(1, seed=seed, robot=robot)[0]
    sim = Simulation(profile)
    sim.reset(Q_READY, throw)

    n_steps = len(throw.t_s) + 300
    p_ball = np.empty((n_steps, 3))
    first_contact, contact_step = "", n_steps
    for k in range(n_steps):
        q, qd = sim.arm_state()
        tau = robot.gravity(q) + HOLD_KP * (Q_READY - q) - HOLD_KD * qd
        sim.step(np.clip(tau, -robot.tau_max, robot.tau_max))
        p_ball[k] = sim.ball_position()
        if not first_contact and sim.ball_in_contact():
            first_contact, contact_step = _ball_contact_name(sim), k
    # Sample k of the record is the state after k + 1 steps: time t_s[k + 1] of the throw.
    m = min(contact_step, len(throw.t_s) - 1)
    gap = float(np.max(np.linalg.norm(p_ball[:m] - throw.p_world[1 : m + 1], axis=1)))

    k_aim = int(np.argmin(np.linalg.norm(throw.p_world - throw.p_aim, axis=1)))
    # The same release in a vacuum: where it would cross the aim point's plane instead.
    vacuum = BallParams(drag_coefficient=0.0)
    t, p_vac, v_vac = integrate_flight(
        throw.p_world[0][None], throw.v_release[None], 1.0, ball=vacuum
    )
    _, cross_vac = crossing_of_plane_x(t, p_vac, v_vac, throw.p_aim[:1])
    drag_miss = float(np.linalg.norm(cross_vac[0] - throw.p_aim))

    # Picture at the instant the ball passes the aim point, its flight drawn as a trail.
    sim.reset(Q_READY, throw)
    for _ in range(k_aim):
        q, qd = sim.arm_state()
        sim.step(
            np.clip(
                robot.gravity(q) + HOLD_KP * (Q_READY - q) - HOLD_KD * qd,
                -robot.tau_max,
                robot.tau_max,
            )
        )
    trail = throw.p_world[::10]
    views = [
        render_view(sim.model, sim.data, cam, trail_world=trail, markers_world=throw.p_aim[None])
        for cam in ("view_far", "view_close")
    ]
    picture = out_dir / "demo.png"
    save_png(picture, np.concatenate(views, axis=1))
    throw_path = out_dir / "throw.csv"
    write_throw(throw_path, throw, comment=f"catchmap demo: scenario default, seed {seed}")
    return DemoResult(
        throw_name=throw.name,
        speed_mps=float(np.linalg.norm(throw.v_release)),
        p_release=throw.p_world[0],
        p_aim=throw.p_aim,
        t_aim_s=float(throw.t_s[k_aim]),
        drag_miss_m=drag_miss,
        sim_vs_model_m=gap,
        first_contact=first_contact,
        feasibility=catch_feasibility(Mapping(robot), flight_states(throw), throw.name).line(),
        warnings=sim.warnings(),
        files=(picture, throw_path),
    )


def _ball_contact_name(sim) -> str:
    ball_geom = sim.model.geom("ball").id
    for c in sim.data.contact[: sim.data.ncon]:
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        if ball_geom in (g1, g2):
            other = g2 if g1 == ball_geom else g1
            body = sim.model.body(int(sim.model.geom_bodyid[other])).name
            return sim.model.geom(other).name or body
    return ""


__all__ = ["DEFAULT_SCENARIO", "DemoResult", "run_demo"]
