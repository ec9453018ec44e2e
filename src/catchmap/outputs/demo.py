"""`catchmap demo`: one default throw caught in simulation with the shipped mapping.

Writes joint-angle and torque plots, a strip of frames every 33 ms (the paper's Figs. 3-4:
a far and a close view), the throw and its record, and an HTML report with its replay
(``report/index.html``); prints a short summary.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FRAME_INTERVAL_S = 0.033  # the paper's photo sequences


@dataclass(frozen=True)
class DemoResult:
    """What the demo measured and wrote."""

    lines: tuple[str, ...]
    record: dict
    files: tuple[Path, ...]
    seconds: float

    def summary(self) -> str:
        return "\n".join(
            [*self.lines, *(f"wrote {p}" for p in self.files), f"demo took {self.seconds:.1f} s"]
        )


def run_demo(
    out_dir: Path,
    profile: str = "highspeed",
    seed: int = 0,
    vision: str = "stereo",
    controller: str = "direct",
) -> DemoResult:
    """Throw 0 of ``seed`` against the catching controller; plots, frames and record.

    ``vision``: what the controller sees (``ideal``, ``stereo`` or ``rendered``);
    ``controller``: which one catches (:mod:`catchmap.control.registry`)."""
    from catchmap.arm.robot import Robot
    from catchmap.ball.flight import flight_states
    from catchmap.ball.scenarios import generate_throws
    from catchmap.ball.throw_file import write_throw
    from catchmap.evaluation.episode import build_rig, run_throw
    from catchmap.evaluation.record import Log, record_dict
    from catchmap.files import replaced_folder, write_atomic, write_json
    from catchmap.mapping.learned import load_default_mapping
    from catchmap.mapping.trace import catch_feasibility

    start = time.perf_counter()
    out_dir = Path(out_dir)
    # The folder is replaced whole at the end: an interrupted or failed demo leaves the
    # earlier one as it was, and a folder catchmap did not write is refused first.
    with replaced_folder(out_dir, "demo") as folder:
        robot = Robot(profile)
        rig = build_rig(
            profile, learned=load_default_mapping(robot), vision=vision, controller_name=controller
        )
        throw = generate_throws(1, seed=seed, robot=robot)[0]
        feasibility = catch_feasibility(rig.mapping, flight_states(throw))
        log = Log()
        record = run_throw(throw, rig=rig, log=log)
        write_atomic(
            folder / "joints.png", _joint_plot(robot, np.array(log.t_s), log, record, profile)
        )
        _write_frames(folder / "frames.png", rig.sim.model, log, record)
        write_throw(
            folder / "throw.csv", throw, comment=f"catchmap demo: paper scenario, seed {seed}"
        )
        write_json(folder / "record.json", record_dict(record))
        _write_report(folder / "report", record, profile, seed, vision, controller)
    names = ("joints.png", "frames.png", "throw.csv", "record.json", "report/index.html")
    return DemoResult(
        _summary_lines(throw, record, feasibility, profile, vision, rig.sim.warnings()),
        record_dict(record),
        tuple(out_dir / name for name in names),
        time.perf_counter() - start,
    )


def _write_report(folder: Path, record, profile, seed, vision, controller) -> Path:
    """The HTML report of the demo's one throw, with its replay."""
    from catchmap.evaluation.record import json_ready, record_dict
    from catchmap.evaluation.stats import summarize
    from catchmap.outputs.report import results_of, write_report

    doc = {
        **summarize([record], 0.0).as_dict(),
        "controller": controller,
        "profile": profile,
        "scenario": "paper",
        "seed": seed,
        "vision": vision,
        "vision_config": None,
        "throws": [record_dict(record)],
    }
    return write_report(results_of(json_ready(doc), "catchmap demo"), folder, replays=1)


def _write_frames(path: Path, model, log, record) -> None:
    """Twelve frames 33 ms apart, the eighth at the catch (or mid-run for a miss)."""
    from catchmap.sim.render import render_strip, save_png

    t = np.array(log.t_s)
    t_mark = record.t_catch_s if np.isfinite(record.t_catch_s) else float(t[len(t) // 2])
    times = t_mark + FRAME_INTERVAL_S * np.arange(-7, 5)
    picks = [int(np.argmin(np.abs(t - tf))) for tf in times if t[0] <= tf <= t[-1]]
    save_png(path, render_strip(model, [log.qpos[k] for k in picks], ("view_far", "view_close")))


def _ball_line(ball) -> str:
    if ball is None:
        return "the ball: nominal"
    return (
        f"the real ball (the estimator assumes the nominal one): C_d {ball.drag_coefficient:.3f}, "
        f"mass {ball.mass * 1e3:.1f} g, radius {ball.radius * 1e3:.1f} mm"
    )


def _summary_lines(throw, record, feasibility, profile, vision, warnings) -> tuple[str, ...]:
    speed = float(np.linalg.norm(throw.v_release))
    r0 = throw.p_world[0]
    verdict = "CAUGHT" if record.success else f"MISSED ({record.reason})"
    if record.success and not feasibility.feasible:
        verdict = "CAUGHT BY IMPACT (this profile cannot velocity-match the throw)"
    return (
        f"throw {throw.name}: released at ({r0[0]:.2f}, {r0[1]:.2f}, {r0[2]:.2f}) m at "
        f"{speed:.1f} m/s; arm profile {profile}; vision {vision}",
        _ball_line(throw.ball),
        feasibility.line(),
        f"{verdict}: motion start t0 = {record.t0_s * 1e3:.0f} ms, catch at "
        f"{record.t_catch_s * 1e3:.0f} ms"
        + (
            f" ({record.catch_kind}): caged in the closed hand, the arm at rest for 0.5 s"
            if record.success
            else ""
        ),
        f"at the catch: hand-ball error {record.pos_error_m * 1e3:.1f} mm, relative speed "
        f"{record.rel_speed_mps:.2f} m/s; at first contact {record.contact_speed_mps:.2f} m/s",
        "peak |tau|/tau_max "
        + ", ".join(f"{v:.2f}" for v in record.peak_tau_ratio)
        + "; peak |qd|/qd_max "
        + ", ".join(f"{v:.2f}" for v in record.peak_qd_ratio),
        (
            f"ball estimate at the catch: {record.est_pos_error_m * 1e3:.1f} mm, "
            f"{record.est_vel_error_mps:.3f} m/s off"
            if vision != "ideal"
            else "ball state: the simulation's truth"
        ),
        f"tracking error {record.tracking_error_rad * 1e3:.1f} mrad; MuJoCo warnings: "
        + (", ".join(warnings) or "none"),
    )


def _joint_plot(robot, t, log, record, profile) -> bytes:
    from catchmap.files import figure_png, pyplot

    plt = pyplot()

    q, q_des, tau = np.array(log.q), np.array(log.q_des), np.array(log.tau)
    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True, constrained_layout=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j in range(robot.nq):
        axes[0].plot(t * 1e3, q[:, j], color=colors[j], lw=2, label=f"J{j + 1}")
        axes[0].plot(t * 1e3, q_des[:, j], color=colors[j], lw=1, ls="--")
        axes[1].plot(
            t * 1e3,
            tau[:, j] / robot.tau_max[j],
            color=colors[j],
            lw=1.5,
            label=f"J{j + 1} (limit {robot.tau_max[j]:.0f} N m)",
        )
    for ax in axes:
        if np.isfinite(record.t_catch_s):
            ax.axvline(record.t_catch_s * 1e3, color="k", lw=0.8, ls=":")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[1].axhline(1.0, color="tab:red", lw=0.8, ls=":")
    axes[1].axhline(-1.0, color="tab:red", lw=0.8, ls=":")
    axes[0].set(
        ylabel="joint angle [rad] (dashed: desired)",
        title=f"catch of a default throw ({profile} profile); dotted line: the catch",
    )
    axes[1].set(xlabel="time from release [ms]", ylabel="torque / limit [-]")
    return figure_png(fig, dpi=110)
