"""Comparisons at several points: every family (the benchmark card), or one setting swept
(camera rate, latency, the distance a ball is first seen at) — ``catchmap compare
--families`` and ``--sweep``.

Each point is a whole :class:`~catchmap.evaluation.compare.Comparison`: the same throws
through every controller. Across the points of a sweep the throws are the same flights too
(same seed); only the setting differs, so a curve shows what that setting does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from catchmap.errors import CatchmapError
from catchmap.evaluation.compare import Comparison
from catchmap.files import pyplot, save_figure

# What `--sweep AXIS=...` can sweep: (unit of the values given, label of the plot's axis,
# low, high). fps and latency are the cameras' (VisionConfig.rate_hz, latency_s); distance
# is the `late` family's distance to the shoulder at which the ball is first seen.
SWEEPS: dict[str, tuple[str, str, float, float]] = {
    "fps": ("Hz", "camera frame rate [Hz]", 30.0, 1000.0),
    "latency": ("s", "vision latency [ms]", 0.0, 0.5),
    "distance": ("m", "first seen at, from the shoulder [m] (late family)", 0.5, 3.0),
    "calibration": ("deg", "camera calibration error, rotation [deg]", 0.0, 10.0),
    "jitter": ("s", "frame timing jitter, standard deviation [ms]", 0.0, 0.001),
    "distortion": ("-", "lens model's coefficient error [fraction]", 0.0, 0.5),
    "delay": ("s", "actuation delay [ms]", 0.0, 0.05),
    "filter": ("rad/s", "joint velocity filter corner [rad/s]", 10.0, 1e5),
}
# The sweeps of the cameras and of the joints (catchmap.sim.joints.JointConfig), by the
# flag each sets.
CAMERA_SWEEPS = {
    "fps": "fps",
    "latency": "latency",
    "calibration": "calibration_deg",
    "jitter": "frame_jitter",
    "distortion": "distortion_error",
}
JOINT_SWEEPS = {"delay": "actuation_delay", "filter": "velocity_filter"}
# Sweeps plotted in milliseconds, and on a log axis.
_MS_AXES, _LOG_AXES = ("latency", "jitter", "delay"), ("fps", "filter")


def parse_sweep(text: str) -> tuple[str, list[float]]:
    """``"AXIS=V1,V2,..."`` → (axis, values); a malformed one is a one-line error."""
    axis, _, values = text.partition("=")
    axis = axis.strip()
    if axis not in SWEEPS or not values.strip():
        raise CatchmapError(
            f"--sweep must be AXIS=V1,V2,... with AXIS one of {', '.join(SWEEPS)}, got {text!r}"
        )
    unit, _, low, high = SWEEPS[axis]
    try:
        numbers = [float(v) for v in values.split(",") if v.strip()]
    except ValueError:
        raise CatchmapError(
            f"--sweep {axis}: values must be numbers [{unit}], got {values!r}"
        ) from None
    bad = [v for v in numbers if not (math.isfinite(v) and low <= v <= high)]
    if bad or len(numbers) < 2 or len(set(numbers)) != len(numbers):
        raise CatchmapError(
            f"--sweep {axis}: give at least two different values in [{low:g}, {high:g}] "
            f"{unit}, got {values!r}"
        )
    return axis, numbers


def point_label(axis: str, value) -> str:
    """A point's name, also its folder in ``--out``: the family, or e.g. ``fps-250``."""
    if axis == "family":
        return str(value)
    return f"{axis}-{value:g}"


@dataclass(frozen=True, eq=False)
class Point:
    """One point of a study, planned before anything runs.

    Attributes:
        axis: ``"family"`` or a key of :data:`SWEEPS`.
        value: the family, or the swept value.
        changes: the campaign's settings this point sets, by the name of ``catchmap
            compare``'s flag (``scenario``, ``fps``, ``actuation_delay``, ...).
    """

    axis: str
    value: str | float
    changes: dict


def plan_study(families: str | None, sweep: str | None, settings: dict) -> list[Point] | None:
    """The points of ``--families F1,F2|all`` or ``--sweep AXIS=V1,V2``; None for neither.

    Args:
        families, sweep: the flags' texts (at most one given).
        settings: the campaign's other settings by flag name (``throws``, ``scenario``,
            ``vision``, ``exact_joints`` and each swept flag; a flag not given is None).

    Raises:
        CatchmapError: a flag that is malformed, or that a point would set (one line).
    """
    from catchmap.ball.scenarios import SCENARIOS

    if families is None and sweep is None:
        return None
    if settings.get("throws") is not None:
        raise CatchmapError("--families and --sweep generate their throws; drop --throws")
    if families is not None:
        if settings.get("scenario") is not None:
            raise CatchmapError("--families names the families; drop --scenario")
        given = [f.strip() for f in families.split(",") if f.strip()]
        names = list(SCENARIOS) if given == ["all"] else given
        unknown = [f for f in names if f not in SCENARIOS]
        if unknown or not names or len(set(names)) != len(names):
            raise CatchmapError(
                f"--families must name different families of {', '.join(SCENARIOS)} "
                f"(or all), got {families!r}"
            )
        return [Point("family", f, {"scenario": f}) for f in names]
    axis, values = parse_sweep(sweep)
    if axis == "distance":
        if settings.get("scenario") not in (None, "late"):
            raise CatchmapError("--sweep distance sweeps the late family; drop --scenario")
        return [Point(axis, v, {"scenario": "late"}) for v in values]
    flag = {**CAMERA_SWEEPS, **JOINT_SWEEPS}[axis]
    given = f"--{flag.replace('_', '-')}"
    if axis in JOINT_SWEEPS and settings.get("exact_joints"):
        raise CatchmapError(f"--sweep {axis} sets the joints at each point; drop --exact-joints")
    if axis in JOINT_SWEEPS and settings.get(flag) is not None:
        raise CatchmapError(f"--sweep {axis} sets the joints at each point; drop {given}")
    if axis in CAMERA_SWEEPS and settings.get("vision") == "ideal":
        raise CatchmapError(
            f"--sweep {axis} sets the cameras; it means nothing with --vision ideal"
        )
    if axis in CAMERA_SWEEPS and settings.get(flag) is not None:
        raise CatchmapError(f"--sweep {axis} sets {given} at each point; drop {given}")
    return [Point(axis, v, {flag: v}) for v in values]


def distance_throws(distance_m: float, n: int, seed: int) -> list:
    """The ``late`` family's throws first seen exactly ``distance_m`` from the shoulder
    (a ``distance`` sweep's point: the same flights at every point, seen later)."""
    from dataclasses import replace

    from catchmap.ball.scenarios import SCENARIOS, generate_throws

    late = replace(SCENARIOS["late"], visible_within_m=(distance_m, distance_m))
    return generate_throws(n, seed=seed, scenario=late)


@dataclass(frozen=True)
class Study:
    """Comparisons at several points of one axis.

    Attributes:
        axis: ``"family"`` (the benchmark card) or a key of :data:`SWEEPS`.
        values: the family names, or the swept values (in the units of :data:`SWEEPS`).
        comparisons: one per value, in their order.
    """

    axis: str
    values: list
    comparisons: list[Comparison]

    @property
    def controllers(self) -> list[str]:
        return list(self.comparisons[0].records)

    def as_dict(self) -> dict:
        """``{"axis": ..., "points": [{"value": v, "controllers": ..., "paired": ...,
        "throws": ...}, ...]}``."""
        points = [
            {"value": value, **comparison.as_dict()}
            for value, comparison in zip(self.values, self.comparisons, strict=True)
        ]
        return {"axis": self.axis, "points": points}

    def card(self) -> str:
        """A Markdown table: one row per point, one column per controller, each cell the
        success with its 95% interval; below it, the paired counts against the first
        controller with their exact McNemar p."""
        names, first = self.controllers, self.controllers[0]
        head = "family" if self.axis == "family" else f"{self.axis} [{SWEEPS[self.axis][0]}]"
        rows = [
            f"| {head} | n | catchable | bound violations | "
            + " | ".join(f"`{n}`" for n in names)
            + " |"
        ]
        rows.append("|---|---|---|---|" + "---|" * len(names))
        for value, comparison in zip(self.values, self.comparisons, strict=True):
            cells = []
            for name in names:
                s = comparison.summaries[name]
                lo, hi = s.success_ci95
                cells.append(f"{s.success_rate:.1%} ({lo:.1%}–{hi:.1%})")
            n = len(comparison.records[first])
            share = catchable_share(comparison)
            able = "–" if share is None else f"{share:.1%}"
            violations = comparison.bound_violations()
            broken = "–" if violations is None else str(violations)
            rows.append(
                f"| {_value(self.axis, value)} | {n} | {able} | {broken} | "
                + " | ".join(cells)
                + " |"
            )
        rows += ["", f"Paired against `{first}` (caught only by it / only by the other, p):", ""]
        for value, comparison in zip(self.values, self.comparisons, strict=True):
            pairs = comparison.paired()
            parts = []
            for name in names[1:]:
                d = pairs[f"{first} vs {name}"]
                parts.append(
                    f"`{name}` {d[f'only_{first}']}/{d[f'only_{name}']} (p = {d['mcnemar_p']:.2g})"
                )
            rows.append(f"- {_value(self.axis, value)}: " + "; ".join(parts))
        return "\n".join(rows)


def catchable_share(comparison: Comparison) -> float | None:
    """The share of a point's throws the envelope's bound calls catchable (a property of
    the throws, the same for every controller); None where they were not analysed."""
    records = next(iter(comparison.records.values()))
    analysed = [r.catchable for r in records if r.catchable is not None]
    return sum(analysed) / len(analysed) if analysed else None


def _value(axis: str, value) -> str:
    return str(value) if axis == "family" else f"{value:g}"


def plot_study(study: Study, path: Path, title: str) -> None:
    """Success per point and controller with 95% intervals, as a PNG: grouped bars per
    family, or one curve per controller against the swept setting."""
    plt = pyplot()
    names = study.controllers
    fig, ax = plt.subplots(figsize=(9.0, 3.8), dpi=120)
    for k, name in enumerate(names):
        rates = np.array([100 * c.summaries[name].success_rate for c in study.comparisons])
        ci = np.array([c.summaries[name].success_ci95 for c in study.comparisons]) * 100
        err = [np.maximum(rates - ci[:, 0], 0), np.maximum(ci[:, 1] - rates, 0)]
        if study.axis == "family":
            width = 0.8 / len(names)
            x = np.arange(len(study.values)) + (k - (len(names) - 1) / 2) * width
            ax.bar(x, rates, width, yerr=err, capsize=2, label=name)
        else:
            x = np.array(study.values, dtype=float) * (1e3 if study.axis in _MS_AXES else 1)
            dodge = (k - (len(names) - 1) / 2) * 0.012  # so the intervals do not hide
            if study.axis in _LOG_AXES:
                x = x * np.exp(dodge * np.log(x.max() / x.min()))
            else:
                x = x + dodge * (x.max() - x.min())
            ax.errorbar(x, rates, yerr=err, marker="o", capsize=3, label=name)
    shares = [catchable_share(c) for c in study.comparisons]
    if all(share is not None for share in shares):
        x = np.arange(len(study.values)) if study.axis == "family" else np.array(study.values)
        x = x * (1e3 if study.axis in _MS_AXES else 1)
        ax.plot(x, [100 * v for v in shares], "k--", lw=1, marker="_", ms=14,
                label="catchable (a bound)")  # fmt: skip
    if study.axis == "family":
        ax.set_xticks(np.arange(len(study.values)), study.values)
    else:
        ax.set_xlabel(SWEEPS[study.axis][1])
        if study.axis in _LOG_AXES:
            ax.set_xscale("log")
            ax.minorticks_off()
            ax.set_xticks(study.values, [f"{v:g}" for v in study.values])
        if study.axis == "distance":
            ax.invert_xaxis()  # from far to near: less and less time
    ax.set_ylim(0, 105)
    ax.set_ylabel("caught [%] (95% CI)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    save_figure(fig, path)
