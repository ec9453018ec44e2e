"""Figures of the paper, reproduced: Fig. 2 (the elbow with and without optimized α*)."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from catchmap.files import replaced_folder, write_atomic


@dataclass(frozen=True)
class Figure2:
    """Fig. 2's curves and what they show.

    Attributes:
        t_s: time from the motion start [s], shape (n,).
        q_opt, q_unopt: elbow angle [rad] with α* and with α* = 0 (same start correction).
        tau_opt, tau_unopt: elbow torque command [N m].
        tau_all_opt, tau_all_unopt: peak |τ| per joint over the throw [N m], shape (m,).
        files: what was written.
    """

    throw_name: str
    t_s: np.ndarray
    q_opt: np.ndarray
    q_unopt: np.ndarray
    tau_opt: np.ndarray
    tau_unopt: np.ndarray
    tau_all_opt: np.ndarray
    tau_all_unopt: np.ndarray
    cost_ratio: float
    files: tuple[Path, ...]

    def summary(self) -> str:
        """What the figure shows, in a few lines."""
        return "\n".join(
            [
                f"Fig. 2 for throw {self.throw_name}: motion start to catch in "
                f"{self.t_s[-1] * 1e3:.0f} ms",
                f"the elbow swings out from {self.q_opt[0]:.2f} rad to "
                f"{np.min(self.q_opt):.2f} rad optimized, {np.min(self.q_unopt):.2f} rad "
                "unoptimized, and back to "
                f"{self.q_opt[-1]:.2f} rad at the catch",
                f"peak |elbow torque|: optimized {np.max(np.abs(self.tau_opt)):.1f} N m, "
                f"unoptimized {np.max(np.abs(self.tau_unopt)):.1f} N m",
                "peak |torque| per joint [N m]: optimized "
                + ", ".join(f"{v:.0f}" for v in self.tau_all_opt)
                + "; unoptimized "
                + ", ".join(f"{v:.0f}" for v in self.tau_all_unopt),
                f"cost E optimized / unoptimized: {self.cost_ratio:.3f}",
                *[f"wrote {p}" for p in self.files],
            ]
        )


def figure2(
    out_dir: Path, profile: str = "highspeed", seed: int = 0, mapping_path: Path | None = None
) -> Figure2:
    """Elbow angle and torque command against time for one throw, optimized vs not."""
    from catchmap.arm.robot import Robot
    from catchmap.ball.flight import flight_states
    from catchmap.ball.scenarios import generate_throws
    from catchmap.files import check_folder
    from catchmap.learning.problem import prepare
    from catchmap.learning.report import report_throw
    from catchmap.mapping.learned import load_default_mapping, load_mapping
    from catchmap.mapping.mapping import Mapping
    from catchmap.mapping.trace import trace_throw

    out_dir = check_folder(out_dir, "figure2")  # refused before any work, written at the end
    robot = Robot(profile)
    learned = load_mapping(mapping_path, robot) if mapping_path else load_default_mapping(robot)
    mapping = Mapping(robot, learned.spec)
    throw = generate_throws(1, seed=seed, robot=robot)[0]
    data = prepare(mapping, trace_throw(mapping, flight_states(throw), throw.name))
    curves = {}
    for label, alpha in (("opt", learned.alpha), ("unopt", np.zeros_like(learned.alpha))):
        q, qd, qdd = data.desired(alpha)
        tau = np.array([robot.inverse_dynamics(*row) for row in zip(q, qd, qdd, strict=True)])
        curves[label] = (q, tau)
    rep = report_throw(robot, data, learned.alpha)
    rep0 = report_throw(robot, data, np.zeros_like(learned.alpha))
    t = data.trace.t_s - data.trace.t_s[0]
    i = mapping.spec.elbow
    png_path, csv_path = out_dir / "figure2.png", out_dir / "figure2.csv"
    title = (
        f"Fig. 2 reproduced ({profile} profile): throw {throw.name}, "
        f"catch at {t[-1] * 1e3:.0f} ms after the motion start"
    )
    with replaced_folder(out_dir, "figure2") as folder:
        plot = _plot(t, curves, i, mapping.spec.q_alpha, robot.tau_max, title)
        write_atomic(folder / png_path.name, plot)
        write_atomic(folder / csv_path.name, _csv(t, curves, i))
    return Figure2(
        throw.name,
        t,
        curves["opt"][0][:, i],
        curves["unopt"][0][:, i],
        curves["opt"][1][:, i],
        curves["unopt"][1][:, i],
        np.max(np.abs(curves["opt"][1]), axis=0),
        np.max(np.abs(curves["unopt"][1]), axis=0),
        rep.cost / rep0.cost,
        (png_path, csv_path),
    )


def _plot(t, curves, i, q_alpha, tau_max, title) -> bytes:
    """The three panels as PNG bytes: elbow angle, elbow torque, shoulder torque."""
    from catchmap.files import figure_png, pyplot

    plt = pyplot()

    shoulder = 1  # J2, shoulder pitch: where the optimization matters most
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    for label, style, name in (
        ("opt", "-", "optimized α*"),
        ("unopt", "--", "unoptimized (α* = 0)"),
    ):
        q, tau = curves[label]
        axes[0].plot(t * 1e3, q[:, i], style, lw=2, label=name)
        axes[1].plot(t * 1e3, tau[:, i], style, lw=2, label=name)
        axes[2].plot(t * 1e3, tau[:, shoulder], style, lw=2, label=name)
    axes[0].axhline(q_alpha, color="grey", lw=0.8, ls=":")
    axes[0].text(t[0] * 1e3, q_alpha, " q_α (catch)", va="bottom", color="grey")
    for sign in (1, -1):
        axes[1].axhline(sign * tau_max[i], color="tab:red", lw=0.8, ls=":")
        axes[2].axhline(sign * tau_max[shoulder], color="tab:red", lw=0.8, ls=":")
    x_label = "time from motion start [ms]"
    axes[0].set(xlabel=x_label, ylabel="elbow angle q4 [rad]", title="(a) elbow joint angle")
    axes[1].set(
        xlabel=x_label,
        ylabel="elbow torque command τ4 [N m]",
        title=f"(b) elbow torque command (limits ±{tau_max[i]:.0f} N m)",
    )
    axes[2].set(
        xlabel=x_label,
        ylabel="shoulder torque command τ2 [N m]",
        title=f"(c) shoulder pitch torque (limits ±{tau_max[shoulder]:.0f} N m)",
    )
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(title)
    return figure_png(fig, dpi=120)


def _csv(t, curves, i) -> str:
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(["t_s", "q4_opt_rad", "q4_unopt_rad", "tau4_opt_Nm", "tau4_unopt_Nm"])
    for k in range(len(t)):
        writer.writerow(
            [
                f"{t[k]:.4f}",
                f"{curves['opt'][0][k, i]:.6f}",
                f"{curves['unopt'][0][k, i]:.6f}",
                f"{curves['opt'][1][k, i]:.4f}",
                f"{curves['unopt'][1][k, i]:.4f}",
            ]
        )
    return text.getvalue()
