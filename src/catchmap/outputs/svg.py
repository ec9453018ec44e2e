"""Small plots as inline SVG for the HTML report: bars with intervals, histograms, scatter
plots and time series. Every mark carries its series (``data-series``) so the page's legend
can show and hide a series, and a ``<title>`` that the browser shows on hover.

No network reference: inline SVG in HTML needs no namespace, and nothing is linked.
"""

from __future__ import annotations

import html
import itertools
import math
from dataclasses import dataclass

import numpy as np

PALETTE = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860", "#da8bc3", "#8c8c8c")
WIDTH, HEIGHT = 520, 260
LEFT, RIGHT, TOP, BOTTOM = 56, 12, 10, 40


def esc(text) -> str:
    return html.escape(str(text), quote=True)


def color(k: int) -> str:
    return PALETTE[k % len(PALETTE)]


def _ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    from matplotlib.ticker import MaxNLocator

    return [t for t in MaxNLocator(n).tick_values(lo, hi) if lo - 1e-12 <= t <= hi + 1e-12]


def _labels(ticks: list[float]) -> list[str]:
    """Tick labels with as many decimals as their spacing needs (0.5, 1.05, 1.1 apart)."""
    if len(ticks) < 2:
        return [f"{t:g}" for t in ticks]
    step = min(abs(b - a) for a, b in itertools.pairwise(ticks))
    decimals = 0
    while decimals < 8 and abs(step * 10**decimals - round(step * 10**decimals)) > 1e-6:
        decimals += 1
    return [f"{t:.{decimals}f}" for t in ticks]


def _span(values, pad: float = 0.05) -> tuple[float, float]:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return 0.0, 1.0
    lo, hi = min(finite), max(finite)
    if hi - lo < 1e-12:
        lo, hi = lo - 0.5 * max(abs(lo), 1.0), hi + 0.5 * max(abs(hi), 1.0)
    return lo - pad * (hi - lo), hi + pad * (hi - lo)


@dataclass(frozen=True)
class Axes:
    """Data limits mapped onto the plot area of a ``WIDTH`` × ``HEIGHT`` SVG."""

    x0: float
    x1: float
    y0: float
    y1: float
    width: int = WIDTH
    height: int = HEIGHT

    def x(self, value: float) -> float:
        return LEFT + (value - self.x0) / (self.x1 - self.x0) * (self.width - LEFT - RIGHT)

    def y(self, value: float) -> float:
        return (
            self.height
            - BOTTOM
            - (value - self.y0) / (self.y1 - self.y0) * (self.height - TOP - BOTTOM)
        )

    def frame(self, xlabel: str, ylabel: str, xticks=None, xticklabels=None) -> list[str]:
        """Axes, ticks, grid lines and labels."""
        parts = []
        yticks = _ticks(self.y0, self.y1)
        for t, label in zip(yticks, _labels(yticks), strict=True):
            y = self.y(t)
            parts.append(
                f'<line class="grid" x1="{LEFT}" x2="{self.width - RIGHT}" y1="{y:.1f}" '
                f'y2="{y:.1f}"/><text class="tick" x="{LEFT - 4}" y="{y + 3:.1f}" '
                f'text-anchor="end">{esc(label)}</text>'
            )
        xticks = _ticks(self.x0, self.x1) if xticks is None else xticks
        labels = _labels(xticks) if xticklabels is None else xticklabels
        base = self.height - BOTTOM
        for t, label in zip(xticks, labels, strict=True):
            x = self.x(t)
            parts.append(
                f'<line class="axis" x1="{x:.1f}" x2="{x:.1f}" y1="{base}" y2="{base + 4}"/>'
                f'<text class="tick" x="{x:.1f}" y="{base + 15}" text-anchor="middle">'
                f"{esc(label)}</text>"
            )
        parts.append(
            f'<line class="axis" x1="{LEFT}" x2="{self.width - RIGHT}" y1="{base}" y2="{base}"/>'
            f'<line class="axis" x1="{LEFT}" x2="{LEFT}" y1="{TOP}" y2="{base}"/>'
            f'<text class="label" x="{(LEFT + self.width - RIGHT) / 2:.0f}" '
            f'y="{self.height - 6}" text-anchor="middle">{esc(xlabel)}</text>'
            f'<text class="label" transform="rotate(-90)" x="{-(TOP + base) / 2:.0f}" y="14" '
            f'text-anchor="middle">{esc(ylabel)}</text>'
        )
        return parts


def svg(parts: list[str], axes: Axes, title: str) -> str:
    return (
        f'<svg class="plot" viewBox="0 0 {axes.width} {axes.height}" role="img" '
        f'aria-label="{esc(title)}">' + "".join(parts) + "</svg>"
    )


def bars(categories: list[str], series: dict[str, list], ylabel: str, ymax: float) -> str:
    """Grouped bars: per series, per category, (value, low, high) or None; the interval
    as a whisker."""
    axes = Axes(-0.5, len(categories) - 0.5, 0.0, ymax)
    parts = axes.frame("", ylabel, list(range(len(categories))), categories)
    width = 0.8 / max(len(series), 1)
    for k, (name, values) in enumerate(series.items()):
        for i, value in enumerate(values):
            if value is None:
                continue
            v, lo, hi = value
            x = i + (k - (len(series) - 1) / 2) * width
            left, right = axes.x(x - width / 2), axes.x(x + width / 2)
            top, base = axes.y(v), axes.y(0.0)
            tip = f"{name}, {categories[i]}: {v:.3g} ({lo:.3g}–{hi:.3g})"
            parts.append(
                f'<g data-series="{k}"><title>{esc(tip)}</title>'
                f'<rect x="{left:.1f}" y="{top:.1f}" width="{right - left:.1f}" '
                f'height="{base - top:.1f}" fill="{color(k)}"/>'
                f'<line class="whisker" x1="{axes.x(x):.1f}" x2="{axes.x(x):.1f}" '
                f'y1="{axes.y(lo):.1f}" y2="{axes.y(hi):.1f}"/></g>'
            )
    return svg(parts, axes, ylabel)


def histogram(series: dict[str, np.ndarray], xlabel: str, bins: int = 24) -> str:
    """Per series, the share of its values in each bin, as a step outline."""
    finite = {n: np.asarray(v, float)[np.isfinite(v)] for n, v in series.items()}
    every = np.concatenate([v for v in finite.values() if v.size] or [np.zeros(1)])
    lo, hi = float(every.min()), float(every.max())
    if hi - lo < 1e-12:
        lo, hi = lo - 0.5, hi + 0.5
    edges = np.linspace(lo, hi, bins + 1)
    shares = {n: np.histogram(v, edges)[0] / max(v.size, 1) for n, v in finite.items()}
    axes = Axes(lo, hi, 0.0, max(max((s.max() for s in shares.values()), default=0.0), 0.05) * 1.1)
    parts = axes.frame(xlabel, "share of throws")
    for k, (name, share) in enumerate(shares.items()):
        points = [(axes.x(edges[0]), axes.y(0.0))]
        for i, s in enumerate(share):
            points += [(axes.x(edges[i]), axes.y(s)), (axes.x(edges[i + 1]), axes.y(s))]
        points.append((axes.x(edges[-1]), axes.y(0.0)))
        path = " ".join(f"{x:.1f},{y:.1f}" for x, y in points)
        tip = f"{name}: {finite[name].size} values"
        parts.append(
            f'<polyline data-series="{k}" points="{path}" fill="none" stroke="{color(k)}" '
            f'stroke-width="1.6"><title>{esc(tip)}</title></polyline>'
        )
    return svg(parts, axes, xlabel)


def scatter(points: list[tuple], xlabel: str, ylabel: str, equal: bool = False) -> str:
    """Points (x, y, series index, tooltip), each a dot of its series' colour."""
    xlim = _span([p[0] for p in points])
    ylim = _span([p[1] for p in points])
    if equal:  # one metre is as long on both axes
        aspect = (WIDTH - LEFT - RIGHT) / (HEIGHT - TOP - BOTTOM)
        half = max(xlim[1] - xlim[0], (ylim[1] - ylim[0]) * aspect) / 2
        cx, cy = sum(xlim) / 2, sum(ylim) / 2
        xlim, ylim = (cx - half, cx + half), (cy - half / aspect, cy + half / aspect)
    axes = Axes(*xlim, *ylim)
    parts = axes.frame(xlabel, ylabel)
    for x, y, k, tip in points:
        parts.append(
            f'<circle data-series="{k}" cx="{axes.x(x):.1f}" cy="{axes.y(y):.1f}" r="3" '
            f'fill="{color(k)}" fill-opacity="0.75"><title>{esc(tip)}</title></circle>'
        )
    return svg(parts, axes, f"{ylabel} against {xlabel}")


def lines(t: np.ndarray, ys: dict[str, np.ndarray], xlabel: str, ylabel: str, styles=None):
    """Time series sharing ``t``, with a cursor line (class ``cursor``) that the replay
    moves; returns (svg, axes) so that the page knows where the cursor goes. ``styles``: per
    name, extra attributes (a dash); a styled series joins the plain one of its colour."""
    values = np.concatenate([np.asarray(y, float).ravel() for y in ys.values()])
    axes = Axes(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1.0, *_span(values))
    parts = axes.frame(xlabel, ylabel)
    for k, (name, y) in enumerate(ys.items()):
        dash = "" if styles is None else styles.get(name, "")
        plain = len(ys) - len(styles or {})
        s = k % plain if plain else k
        path = " ".join(f"{axes.x(a):.1f},{axes.y(b):.1f}" for a, b in zip(t, y, strict=True))
        parts.append(
            f'<polyline data-series="{s}" points="{path}" fill="none" '
            f'stroke="{color(s)}" stroke-width="1.4" {dash}><title>{esc(name)}</title>'
            "</polyline>"
        )
    parts.append(
        f'<line class="cursor" x1="{LEFT}" x2="{LEFT}" y1="{TOP}" y2="{axes.height - BOTTOM}"/>'
    )
    return svg(parts, axes, ylabel), axes
