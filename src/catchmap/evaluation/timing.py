"""The controller's cycle times over a campaign: every ``step`` the closed loop calls,
timed by the wall clock, kept as counts in fixed logarithmic bins (merged exactly across
throws and workers) with the exact largest time and each throw's cold start apart: the
first cycle that is given the ball (the direct controller's mapping inverse without a warm
start, the rivals' first plans).

The times are the machine's, not the simulation's: they go in a campaign's summary
(``controller_cycle_us``), never in a throw's record (records are the same bit for bit
however and wherever a campaign runs).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Bin edges [ns]: 100 ns to 1 s, 4% apart. Bin b holds the times in (EDGES[b-1], EDGES[b]]
# (bin 0: up to 100 ns; the last: beyond 1 s). A quantile is its bin's upper edge: above
# 100 ns at most 4% above the inverted-CDF order statistic (numpy's
# ``method="inverted_cdf"``); the largest time is kept exactly and caps it.
EDGES_NS = np.geomspace(100.0, 1e9, 412)


@dataclass
class CycleLog:
    """One throw's cycles as the loop times them: ``times`` [ns] in order, and the index of
    the first cycle given the ball (None: never)."""

    times: list = field(default_factory=list)
    first_seen: int | None = None

    def add(self, ns: int, seen: bool) -> None:
        """A cycle of ``ns`` nanoseconds; ``seen``: it was given the ball."""
        self.times.append(ns)
        if seen and self.first_seen is None:
            self.first_seen = len(self.times) - 1


@dataclass(frozen=True)
class CycleTimes:
    """One throw's cycle times in bins: ``bins`` (indices of :data:`EDGES_NS`, the last +1
    beyond it) with their ``counts``; ``max_ns`` the largest; ``first_seen_ns`` the first
    cycle given the ball (None: none was)."""

    bins: tuple[int, ...] = ()
    counts: tuple[int, ...] = ()
    max_ns: int = 0
    first_seen_ns: int | None = None

    @classmethod
    def of_throw(cls, log: CycleLog) -> CycleTimes:
        times = np.asarray(log.times, dtype=np.int64)
        if not len(times):
            return cls()
        counts = np.bincount(np.searchsorted(EDGES_NS, times), minlength=len(EDGES_NS) + 1)
        (bins,) = np.nonzero(counts)
        first = None if log.first_seen is None else int(times[log.first_seen])
        return cls(
            tuple(int(b) for b in bins),
            tuple(int(counts[b]) for b in bins),
            int(times.max()),
            first,
        )


class CycleTotals:
    """Cycle times of many throws, added as they finish (a fixed count array: what a
    campaign holds does not grow with its throws, but for one number a throw)."""

    def __init__(self) -> None:
        self.counts = np.zeros(len(EDGES_NS) + 1, dtype=np.int64)
        self.max_ns = 0
        self.first_seen_ns: list[int] = []

    def add(self, part: CycleTimes) -> None:
        if part.counts:  # none: a throw that raised before its first cycle
            self.counts[list(part.bins)] += np.asarray(part.counts, dtype=np.int64)
            self.max_ns = max(self.max_ns, part.max_ns)
        if part.first_seen_ns is not None:
            self.first_seen_ns.append(part.first_seen_ns)

    @property
    def cycles(self) -> int:
        return int(self.counts.sum())

    def quantile_ns(self, q: float) -> float:
        """The ``q`` quantile [ns], as its bin's upper edge, capped by the largest time."""
        rank = np.cumsum(self.counts)
        if not rank[-1]:
            return float("nan")
        b = int(np.searchsorted(rank, q * rank[-1]))
        b = min(max(b, int(np.flatnonzero(self.counts)[0])), len(EDGES_NS))
        return float(min(EDGES_NS[b], self.max_ns)) if b < len(EDGES_NS) else float(self.max_ns)

    def as_dict(self) -> dict | None:
        """``{"cycles", "median", "p99", "p999", "max", "first_seen_median",
        "first_seen_max"}`` [µs] (None without a cycle; the first-seen ones None where no
        throw's controller was given the ball)."""
        if not self.cycles:
            return None
        first = np.array(self.first_seen_ns, dtype=float)
        seen = len(first) > 0
        return {
            "cycles": self.cycles,
            "median": self.quantile_ns(0.5) / 1e3,
            "p99": self.quantile_ns(0.99) / 1e3,
            "p999": self.quantile_ns(0.999) / 1e3,
            "max": self.max_ns / 1e3,
            "first_seen_median": float(np.median(first)) / 1e3 if seen else None,
            "first_seen_max": float(first.max()) / 1e3 if seen else None,
        }
