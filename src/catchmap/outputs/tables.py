"""Results as Markdown tables, generated from campaigns' JSON (``catchmap table``): the
tables of the docs come from here, not typed by hand. One campaign's table
(:func:`markdown_table`), several campaigns' rows in one table (:func:`campaigns_table`,
e.g. every family with each vision), and a safety tally (:func:`safety_table`)."""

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


def campaigns_table(many: list[Results]) -> str:
    """One row per campaign and controller, the campaigns in their order: what it ran
    (family or throw file, vision and camera rate), then :func:`markdown_table`'s columns
    and the stereo estimate's error at the catch; then each campaign's source."""
    head = ["campaign", "controller", "n", "caught (95% CI)", "error, median [mm]"]
    head += ["relative speed, median [m/s]", "mean cost E"]
    head += ["estimate error, median / p95 [mm]", "misses"]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for results in many:
        for group in results.groups:
            cells = _cells(group)
            estimate = group.summary.get("estimate_pos_error_m") or {}
            if estimate.get("median") is None:
                shown = "–"
            else:
                shown = f"{estimate['median'] * 1e3:.1f} / {estimate['p95'] * 1e3:.1f}"
            cells = [_campaign(results, group), *cells[:-1], shown, cells[-1]]
            rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    sources = "; ".join(f"`{r.source}`" for r in many)
    return "\n".join(rows) + f"\n\n*from {sources}*\n"


def safety_table(many: list[Results]) -> str:
    """A safety campaign's tally, one row per campaign and one for all: throws, caught,
    the throws that raised (``error``), those the controller gave up (``mapping``: its
    mapping failed, the ball was lost, a fault), the declines and the unreachable, the
    smallest joint-limit margin and the throws beyond a limit."""
    head = ["campaign", "controller", "throws", "caught", "raised", "gave up", "declined"]
    head += ["unreachable", "smallest joint-limit margin [rad]", "beyond a limit"]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    everything: dict[str, list] = {}
    for results in many:
        for group in results.groups:
            everything.setdefault(group.controller, []).extend(group.records)
            rows.append(_safety_row(_campaign(results, group), group.controller, group.records))
    for controller, records in everything.items():  # all of each controller's throws
        rows.append(_safety_row("all", controller, records))
    sources = "; ".join(f"`{r.source}`" for r in many)
    return "\n".join(rows) + f"\n\n*from {sources}*\n"


def _safety_row(name: str, controller: str, records: list[dict]) -> str:
    n = len(records)
    caught = sum(bool(r["success"]) for r in records)
    reasons = [r["reason"] for r in records if not r["success"]]
    margins = [
        r["joint_limit_margin_rad"] for r in records if r.get("joint_limit_margin_rad") is not None
    ]
    cells = [
        name,
        f"`{controller}`",
        str(n),
        f"{caught / n:.1%}" if n else "–",
        str(reasons.count("error")),
        str(reasons.count("mapping")),
        str(reasons.count("declined")),
        str(reasons.count("unreachable")),
        f"{min(margins):.3f}" if margins else "–",
        str(sum(m < 0 for m in margins)),
    ]
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def _campaign(results: Results, group: Group) -> str:
    """What a campaign ran, in a few words: its point, family or throw file, vision and,
    with cameras, their frame rate."""
    meta = results.meta
    what = group.point or meta.get("scenario") or meta.get("throws_path") or results.source
    parts = [str(what), str(meta.get("vision") or "")]
    rate = (group.vision_config or meta.get("vision_config") or {}).get("rate_hz")
    if meta.get("vision") not in (None, "ideal"):
        parts.append(f"{1000.0 if rate is None else rate:g} fps")
    return ", ".join(p for p in parts if p)
