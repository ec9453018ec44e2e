"""Campaign statistics: success rate with its Wilson interval, error percentiles, misses."""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass

import numpy as np

from catchmap.evaluation.record import ThrowRecord


@dataclass(frozen=True)
class Summary:
    """Monte Carlo figures over a set of throws (JSON-ready via :meth:`as_dict`)."""

    n: int
    success_rate: float
    success_ci95: tuple[float, float]
    miss_reasons: dict
    catch_kinds: dict
    pos_error_m: dict
    rel_speed_mps: dict
    contact_speed_mps: dict
    estimate_pos_error_m: dict
    estimate_vel_error_mps: dict
    peak_tau_ratio_max: list
    peak_qd_ratio_max: list
    joint_limit_margin_rad: float | None
    joint_limit_violations: int
    seconds: float
    throws_per_second: float
    sim_steps: int = 0
    errors: int = 0
    catchable: dict | None = None
    controller_cycle_us: dict | None = None  # this run's cycles (catchmap.evaluation.timing)

    def as_dict(self) -> dict:
        return asdict(self)

    def table(self) -> str:
        """The summary as a small text table."""
        lo, hi = self.success_ci95

        def stats(d, unit, scale=1.0):
            if d["median"] is None:
                return "-"
            return (
                f"median {d['median'] * scale:.1f} {unit}, 95th pct {d['p95'] * scale:.1f} {unit}"
            )

        rows = [
            ("throws", f"{self.n}"),
            ("success", f"{self.success_rate:.1%}  (95% CI {lo:.1%} - {hi:.1%})"),
            ("hand-ball error at catch", stats(self.pos_error_m, "mm", 1e3)),
            ("relative speed at catch", stats(self.rel_speed_mps, "m/s")),
            ("speed at first hand contact", stats(self.contact_speed_mps, "m/s")),
            ("estimate error at catch", stats(self.estimate_pos_error_m, "mm", 1e3)),
            ("estimate speed error at catch", stats(self.estimate_vel_error_mps, "m/s")),
            (
                "peak |tau|/tau_max per joint",
                ", ".join(f"{v:.2f}" for v in self.peak_tau_ratio_max),
            ),
            ("peak |qd|/qd_max per joint", ", ".join(f"{v:.2f}" for v in self.peak_qd_ratio_max)),
            ("joint-limit margin", self._limit_row()),
            ("catchable (a bound)", self._catchable_row()),
            ("catches", ", ".join(f"{k}: {v}" for k, v in self.catch_kinds.items()) or "none"),
            ("misses", ", ".join(f"{k}: {v}" for k, v in self.miss_reasons.items()) or "none"),
            ("errors (throws that raised)", f"{self.errors}"),
            ("controller cycle", self._cycle_row()),
            (
                "throughput",
                f"{self.throws_per_second:.2f} throws/s ({self.seconds:.0f} s, "
                f"{self.sim_steps} simulated steps)",
            ),
        ]
        width = max(len(k) for k, _ in rows)
        return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)

    def _catchable_row(self) -> str:
        c = self.catchable
        if c is None:
            return "-"
        matched = f"; matched on the surface {c['matched_on_surface']}"
        violations = f"; bound violations {c['bound_violations']}"
        if not c["n"]:
            return f"none of {self.n}{matched}{violations}"
        lo, hi = c["success_ci95"]
        return (
            f"{c['n']} of {self.n} ({c['share']:.1%}), caught {c['success_rate']:.1%} "
            f"(95% CI {lo:.1%} - {hi:.1%}){matched}{violations}"
        )

    def _cycle_row(self) -> str:
        c = self.controller_cycle_us
        if c is None:
            return "-"
        return (
            f"median {c['median']:.1f} us, p99 {c['p99']:.1f} us, max {c['max']:.1f} us "
            f"(first with the ball: {_us(c['first_seen_max'])} at most; {c['cycles']} "
            "cycles, this run's)"
        )

    def _limit_row(self) -> str:
        margin = self.joint_limit_margin_rad
        if margin is None:
            return "-"
        if self.joint_limit_violations:
            return (
                f"VIOLATED: {self.joint_limit_violations} throws beyond a joint limit "
                f"(by up to {-margin:.3f} rad)"
            )
        return f"smallest {margin:.3f} rad over the throws, no limit crossed"


def _us(value) -> str:
    return "-" if value is None else f"{value:.1f} us"


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% confidence interval of a success rate (Wilson score)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z**2 / n
    centre = (p + z**2 / (2 * n)) / denom
    half = z * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / denom
    return (float(max(0.0, centre - half)), float(min(1.0, centre + half)))


def summarize(records: list[ThrowRecord], seconds: float, sim_steps: int = 0) -> Summary:
    """Success rate, its interval, error statistics, miss reasons and the throws that
    raised (not caught, counted apart from the misses); ``sim_steps``: the simulated steps
    the throws took, in total."""

    def stats(values):
        v = np.array([x for x in values if np.isfinite(x)])
        if len(v) == 0:
            return {"median": None, "p95": None, "n": 0}
        return {"median": float(np.median(v)), "p95": float(np.percentile(v, 95)), "n": len(v)}

    caught = [r for r in records if r.success]
    peaks = [r for r in records if np.all(np.isfinite(r.peak_tau_ratio))]
    margins = [r.joint_limit_margin_rad for r in records if np.isfinite(r.joint_limit_margin_rad)]
    return Summary(
        n=len(records),
        success_rate=len(caught) / max(len(records), 1),
        success_ci95=wilson_interval(len(caught), len(records)),
        miss_reasons=dict(Counter(r.reason for r in records if not r.success and not r.error)),
        catch_kinds=dict(Counter(r.catch_kind for r in records if r.success)),
        pos_error_m=stats(r.pos_error_m for r in records),
        rel_speed_mps=stats(r.rel_speed_mps for r in records),
        contact_speed_mps=stats(r.contact_speed_mps for r in records),
        estimate_pos_error_m=stats(r.est_pos_error_m for r in records),
        estimate_vel_error_mps=stats(r.est_vel_error_mps for r in records),
        peak_tau_ratio_max=np.max([r.peak_tau_ratio for r in peaks], axis=0).round(3).tolist()
        if peaks
        else [],
        peak_qd_ratio_max=np.max([r.peak_qd_ratio for r in peaks], axis=0).round(3).tolist()
        if peaks
        else [],
        joint_limit_margin_rad=float(min(margins)) if margins else None,
        joint_limit_violations=sum(m < 0 for m in margins),
        seconds=seconds,
        throws_per_second=len(records) / seconds if seconds > 0 else float("nan"),
        sim_steps=sim_steps,
        errors=sum(1 for r in records if r.error),
        catchable=_catchable(records),
    )


def _catchable(records: list[ThrowRecord]) -> dict | None:
    """The throws the envelope's bound calls catchable and the success on them, those whose
    matched catch on the surface is open, and the throws caught that the bound ruled out
    (``bound_violations``: must be 0); None where no throw was analysed."""
    analysed = [r for r in records if r.catchable is not None]
    if not analysed:
        return None
    able = [r for r in analysed if r.catchable]
    caught = sum(r.success for r in able)
    return {
        "n": len(able),
        "share": len(able) / len(analysed),
        "caught": caught,
        "success_rate": caught / len(able) if able else None,
        "success_ci95": wilson_interval(caught, len(able)) if able else None,
        "matched_on_surface": sum(bool(r.matched_on_surface) for r in analysed),
        "bound_violations": sum(r.success for r in analysed if not r.catchable),
    }
