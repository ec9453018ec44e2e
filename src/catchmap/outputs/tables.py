"""Results as Markdown tables, generated from a campaign's JSON (``catchmap table``): the
tables of the docs come from here, not typed by hand."""

from __future__ import annotations

import math

from catchmap.outputs.results_file import Group, Results


def markdown_table(results: Results) -> str:
    """One row per controller (and study point): throws, success with its 95% interval,
    the median hand-ball error and relative speed at the catch, the mean cost E over the
    throws where it is defined, and the misses by reason; then what produced it."""
    study = results.kind == "study"
    head = ["point"] if study else []
    head += ["controller", "n", "caught (95% CI)", "error, median [mm]"]
    head += ["relative speed, median [m/s]", "mean cost E", "misses"]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for group in results.groups:
        cells = [group.point or ""] if study else []
        cells = [c.replace("|", "\\|") for c in cells + _cells(group)]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n\n" + _provenance(results) + "\n"


def _cells(group: Group) -> list[str]:
    summary, records = group.summary, group.records
    rate, ci = summary["success_rate"], summary.get("success_ci95")
    caught = f"{rate:.1%}" + ("" if ci is None else f" ({ci[0]:.1%}–{ci[1]:.1%})")
    costs = [r["cost"] for r in records if r.get("cost") is not None and math.isfinite(r["cost"])]
    misses = summary.get("miss_reasons") or {}
    return [
        f"`{group.controller}`",
        str(len(records)),
        caught,
        _median(summary.get("pos_error_m"), 1e3, 1),
        _median(summary.get("rel_speed_mps"), 1.0, 1),
        f"{sum(costs) / len(costs):.3f}" if costs else "–",
        ", ".join(f"{k} {v}" for k, v in sorted(misses.items(), key=lambda kv: -kv[1])) or "none",
    ]


def _median(stat: dict | None, scale: float, digits: int) -> str:
    if not stat or stat.get("median") is None:
        return "–"
    return f"{stat['median'] * scale:.{digits}f}"


def _provenance(results: Results) -> str:
    """What the table was made from: its file, profile, vision, seed and throws."""
    meta = results.meta
    parts = [f"from `{results.source}`"]
    if meta.get("axis"):
        parts.append(f"a study over {meta['axis']}")
    for key in ("profile", "vision", "seed", "scenario", "throws_path"):
        if key == "scenario" and meta.get("axis") == "family":
            continue  # a card over the families: the document's default family is not it
        if meta.get(key) not in (None, ""):
            parts.append(f"{key} {meta[key]}")
    return "*" + ", ".join(parts) + "*"
