"""Real recorded throws: Qualisys motion-capture files to ball flights and throw files.

The recordings (``shared/data/mocap``, from Project-DeepBlue-Juggling/Jugglebot, "Mocap
Data/For Livestream 41", commit ef087fa4b3ba; its author's terms: "Feel free to do whatever
you want with this data!") hold fixed floor markers and unlabelled markers at 300 Hz, in
millimetres; which unlabelled slot holds which ball changes from frame to frame. This module
links the unlabelled points into tracks (nearest neighbour with a ballistic prediction),
cuts the tracks into free flights (segments a drag-free parabola fits within a few
millimetres), and places flights in the robot's scene with an explicit rigid transform.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from catchmap.ball.throw import Throw
from catchmap.errors import ThrowFileError

G = 9.81


@dataclass(frozen=True)
class Recording:
    """A motion-capture file: ``t_s`` (n,), unlabelled points (n, k, 3) [m] (NaN: empty)."""

    name: str
    t_s: np.ndarray
    points: np.ndarray
    rate_hz: float


def read_qualisys_tsv(path: str | Path) -> Recording:
    """Read a Qualisys TSV export (header block, ``Frame Time`` line, one row per frame)."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ThrowFileError(f"{path}: cannot read motion-capture file ({exc})") from None
    header = {}
    start = None
    for i, line in enumerate(lines):
        if line.startswith("Frame\t"):
            start = i
            break
        key, _, value = line.partition("\t")
        header[key] = value
    if start is None or "FREQUENCY" not in header:
        raise ThrowFileError(f"{path}: not a Qualisys TSV file (no FREQUENCY or Frame line)")
    labelled = len([c for c in header.get("MARKER_NAMES", "").split("\t") if c.strip()])
    rows = [
        [float(x) for x in line.split("\t") if x.strip() != ""]
        for line in lines[start + 1 :]
        if line.strip()
    ]
    width = min(len(r) for r in rows)
    data = np.array([r[:width] for r in rows])
    first = 2 + 3 * labelled
    k = (width - first) // 3
    points = data[:, first : first + 3 * k].reshape(len(data), k, 3) / 1000.0
    points[np.all(points == 0.0, axis=2)] = np.nan
    return Recording(path.stem, data[:, 1], points, float(header["FREQUENCY"]))


def link_tracks(rec: Recording, gate_m: float = 0.12, max_gap: int = 15) -> list[np.ndarray]:
    """Tracks of unlabelled points: arrays (n, 3) over the recording's frames, NaN where the
    track has no point. Nearest neighbour to a ballistic prediction, within ``gate_m``."""
    dt = 1.0 / rec.rate_hz
    n = len(rec.t_s)
    tracks: list[dict] = []
    for f in range(n):
        pts = [p for p in rec.points[f] if np.all(np.isfinite(p))]
        used = set()
        for tr in tracks:
            if not tr["alive"]:
                continue
            gap = f - tr["last"]
            pred = tr["p"] + tr["v"] * gap * dt + np.array([0, 0, -0.5 * G * (gap * dt) ** 2])
            best, dist = None, gate_m * max(1, gap) ** 0.5
            for j, p in enumerate(pts):
                d = np.linalg.norm(p - pred)
                if j not in used and d < dist:
                    best, dist = j, d
            if best is not None:
                used.add(best)
                p = pts[best]
                tr["v"] = (p - tr["p"]) / (gap * dt) if gap > 0 else tr["v"]
                tr["p"], tr["last"] = p, f
                tr["frames"].append((f, p))
            elif gap > max_gap:
                tr["alive"] = False
        for j, p in enumerate(pts):
            if j not in used:
                tracks.append(
                    {"p": p, "v": np.zeros(3), "last": f, "alive": True, "frames": [(f, p)]}
                )
    out = []
    for tr in tracks:
        if len(tr["frames"]) < 10:
            continue
        arr = np.full((n, 3), np.nan)
        for f, p in tr["frames"]:
            arr[f] = p
        out.append(arr)
    return out


def _parabola_rms(t: np.ndarray, p: np.ndarray) -> float:
    """RMS gap of the best drag-free flight (x, y linear; z with −g t²/2) [m]."""
    A = np.column_stack([np.ones_like(t), t])
    target = p.copy()
    target[:, 2] += 0.5 * G * t**2
    coef, *_ = np.linalg.lstsq(A, target, rcond=None)
    return float(np.sqrt(np.mean((A @ coef - target) ** 2)))


def cut_flights(
    rec: Recording,
    track: np.ndarray,
    rms_m: float = 0.006,
    min_duration_s: float = 0.2,
    min_speed: float = 1.5,
) -> list[Throw]:
    """Free flights in a track: maximal runs that a drag-free parabola fits within ``rms_m``,
    at least ``min_duration_s`` long and faster than ``min_speed`` on average."""
    valid = np.where(np.all(np.isfinite(track), axis=1))[0]
    flights = []
    i = 0
    while i < len(valid) - 10:
        j = i + 10
        if _parabola_rms(rec.t_s[valid[i:j]], track[valid[i:j]]) > rms_m:
            i += 1
            continue
        while (
            j < len(valid)
            and valid[j] - valid[j - 1] <= 15
            and _parabola_rms(rec.t_s[valid[i : j + 1]], track[valid[i : j + 1]]) <= rms_m
        ):
            j += 1
        frames = np.arange(valid[i], valid[j - 1] + 1)
        t = rec.t_s[frames]
        duration = t[-1] - t[0]
        speed = np.linalg.norm(track[valid[j - 1]] - track[valid[i]]) / max(duration, 1e-9)
        if duration >= min_duration_s and speed >= min_speed:
            flights.append(
                Throw(t - t[0], track[frames], name=f"{rec.name}-flight{len(flights):02d}")
            )
            i = j
        else:
            i += 1
    return flights


def flights_in(path: str | Path) -> list[Throw]:
    """Every free flight of a motion-capture file, in its own frame (metres)."""
    rec = read_qualisys_tsv(path)
    flights = []
    for track in link_tracks(rec):
        flights.extend(cut_flights(rec, track))
    named = []
    for k, f in enumerate(sorted(flights, key=lambda f: float(np.nanmin(f.t_s)))):
        named.append(Throw(f.t_s, f.p_world, name=f"{rec.name}-flight{k:02d}"))
    return named


@dataclass(frozen=True)
class Placement:
    """A rigid transform from the capture frame to the world frame: p_w = R p + t."""

    R: np.ndarray
    t: np.ndarray

    def apply(self, throw: Throw) -> Throw:
        return Throw(throw.t_s, throw.p_world @ self.R.T + self.t, throw.name + "-placed")

    def describe(self) -> str:
        yaw = np.degrees(np.arctan2(self.R[1, 0], self.R[0, 0]))
        shift = ", ".join(f"{v:.3f}" for v in self.t)
        return f"rotate {yaw:.1f} deg about z, then translate ({shift}) m"


def place_toward(
    throw: Throw, target_world: np.ndarray, lead_s: float = 0.15, min_height_m: float = 0.3
) -> Placement:
    """The yaw-and-shift that turns a flight toward the arm (its horizontal motion along −x)
    and moves it so that, ``lead_s`` before its last sample, it passes ``target_world``; a
    flight that would then start below ``min_height_m`` (a steep throw) is raised until it
    does not, and passes above the target instead."""
    valid = np.all(np.isfinite(throw.p_world), axis=1)
    p, t = throw.p_world[valid], throw.t_s[valid]
    heading = p[-1, :2] - p[0, :2]
    yaw = np.pi - np.arctan2(heading[1], heading[0])
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    k = int(np.argmin(np.abs(t - (t[-1] - lead_s))))
    shift = np.asarray(target_world, dtype=float) - R @ p[k]
    shift[2] += max(0.0, min_height_m - float(np.min(p[:, 2] + shift[2])))
    return Placement(R, shift)


def prediction_errors(flights: list[Throw], horizon_s: float = 0.1, config=None) -> np.ndarray:
    """The estimator run on each flight's measured samples: position errors [m] of its
    prediction ``horizon_s`` ahead against the sample measured then."""
    from catchmap.perception.estimator import BallEstimator, EstimatorConfig

    config = config or EstimatorConfig(meas_sigma_m=0.002)
    errors = []
    for flight in flights:
        est = BallEstimator(config)
        t, p = flight.t_s, flight.p_world
        for k in range(len(t)):
            est.update(t[k], p[k] if np.all(np.isfinite(p[k])) else None)
            if not est.confirmed:
                continue
            j = int(np.searchsorted(t, t[k] + horizon_s))
            if j < len(t) and abs(t[j] - t[k] - horizon_s) < 0.002 and np.all(np.isfinite(p[j])):
                errors.append(np.linalg.norm(est.state_at(t[j]).p - p[j]))
    return np.array(errors)
