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

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from catchmap.ball.throw import Throw
from catchmap.errors import ThrowFileError
from catchmap.files import read_regular

G = 9.81


MAX_TSV_BYTES = 256 * 2**20
"""Largest motion-capture file [bytes]: about half an hour at 300 Hz with 24 markers."""

MAX_RATE_HZ = 100_000.0
"""Highest frame rate [Hz] a FREQUENCY line may give."""


@dataclass(frozen=True)
class Recording:
    """A motion-capture file: ``t_s`` (n,), unlabelled points (n, k, 3) [m] (NaN: empty).

    ``notes`` says what the reader dropped (a last frame cut mid-row), one line each.
    """

    name: str
    t_s: np.ndarray
    points: np.ndarray
    rate_hz: float
    notes: tuple[str, ...] = ()


def read_qualisys_tsv(path: str | Path) -> Recording:
    """Read a Qualisys TSV export (header block, ``Frame Time`` line, one row per frame).

    Rows may be shorter than the ``Frame`` line when they end in empty marker slots (whole
    x, y, z triplets), which are read as no marker; a last row cut mid-row (the file ends
    inside it, or inside a triplet) is dropped with a note, so that no complete frame is
    lost. Anything else is refused.

    Raises:
        ThrowFileError: one line naming the file (and the line) and the fix: not a regular
            file or too large, no FREQUENCY or Frame line, a FREQUENCY that is not a
            positive number of [Hz] or disagrees with the Time column, no frame, a cell that
            is not a number, a damaged row, or time not increasing.
    """
    path = Path(path)
    lines, ends_cleanly = _tsv_lines(path)
    header: dict[str, str] = {}
    start = None
    for i, line in enumerate(lines):
        if line.startswith("Frame\t"):
            start = i
            break
        key, _, value = line.partition("\t")
        header[key] = value
    if start is None or "FREQUENCY" not in header:
        raise ThrowFileError(f"{path}: not a Qualisys TSV file (no FREQUENCY or Frame line)")
    rate_hz = _frequency(path, header["FREQUENCY"])
    labelled = len([c for c in header.get("MARKER_NAMES", "").split("\t") if c.strip()])
    data, numbers, notes = _frames(path, lines, start, 2 + 3 * labelled, ends_cleanly)
    _check_times(path, data[:, 1], numbers, rate_hz)
    first = 2 + 3 * labelled
    k = (data.shape[1] - first) // 3
    points = data[:, first : first + 3 * k].reshape(len(data), k, 3) / 1000.0
    points[np.any(np.isnan(points), axis=2) | np.all(points == 0.0, axis=2)] = np.nan
    return Recording(path.stem, data[:, 1], points, rate_hz, tuple(notes))


def _tsv_lines(path: Path) -> tuple[list[str], bool]:
    """The file's lines, and whether its last line is whole (ends with a line break)."""
    try:
        text = read_regular(path, MAX_TSV_BYTES, ThrowFileError).decode("utf-8-sig")
    except OSError as exc:
        raise ThrowFileError(
            f"{path}: cannot read motion-capture file ({exc.strerror}); check the path"
        ) from None
    except UnicodeDecodeError as exc:
        raise ThrowFileError(
            f"{path}: not UTF-8 text (byte {exc.start}); export it again as TSV"
        ) from None
    return text.splitlines(), text.endswith(("\n", "\r"))


def _frequency(path: Path, value: str) -> float:
    """The frame rate [Hz] of a FREQUENCY line's value, checked."""
    try:
        rate_hz = float(value.strip())
    except ValueError:
        raise ThrowFileError(
            f"{path}: FREQUENCY {value.strip()!r} is not a number; write the frame rate in "
            "[Hz] alone, as Qualisys does ('FREQUENCY<tab>300')"
        ) from None
    if not 0.0 < rate_hz <= MAX_RATE_HZ:
        raise ThrowFileError(
            f"{path}: FREQUENCY {value.strip()} is not a frame rate; it must be in "
            f"(0, {MAX_RATE_HZ:g}] Hz"
        )
    return rate_hz


def _frames(path: Path, lines: list[str], start: int, first: int, ends_cleanly: bool):
    """The frames' cells after the Frame line, shape (n, width) with NaN for empty cells;
    the line number of each; notes on a cut last row."""
    width = len(_cells(lines[start]))
    if width < first or (width - first) % 3:
        raise ThrowFileError(
            f"{path} line {start + 1}: the Frame line has {width} columns, not frame, time, "
            f"{(first - 2) // 3} labelled markers and whole x, y, z triplets; export it again"
        )
    body = [(n, line) for n, line in enumerate(lines[start + 1 :], start + 2) if line.strip()]
    if not body:
        raise ThrowFileError(f"{path}: has a Frame line but no frames; export it with its data")
    rows, numbers, notes = [], [], []
    for number, line in body:
        cells = _cells(line)
        whole = len(cells) >= first and (len(cells) - first) % 3 == 0
        if len(cells) > width:
            raise ThrowFileError(
                f"{path} line {number}: {len(cells)} cells but the Frame line names {width} "
                "columns; the row is damaged, export the recording again"
            )
        if number == body[-1][0] and not (whole and ends_cleanly):
            notes.append(f"{path} line {number}: the last frame is cut mid-row; dropped")
            continue
        if not whole:
            raise ThrowFileError(
                f"{path} line {number}: {len(cells)} cells, not frame, time and whole "
                "x, y, z triplets; the row is damaged, export the recording again"
            )
        rows.append(_values(path, number, cells) + [math.nan] * (width - len(cells)))
        numbers.append(number)
    if not rows:
        raise ThrowFileError(f"{path}: holds no complete frame; export it with its data")
    return np.array(rows), numbers, notes


def _cells(line: str) -> list[str]:
    """A TSV line's cells, the empty ones at its end dropped."""
    cells = line.split("\t")
    while cells and not cells[-1].strip():
        cells.pop()
    return cells


def _values(path: Path, number: int, cells: list[str]) -> list[float]:
    """A row's numbers, NaN for an empty cell; frame and time finite, markers not infinite."""
    try:
        values = [float(c) if c.strip() else math.nan for c in cells]
    except ValueError:
        j, cell = next((j, c) for j, c in enumerate(cells) if not _is_number(c))
        raise ThrowFileError(
            f"{path} line {number} column {j + 1}: {cell.strip()!r} is not a number; "
            "a cell holds a number, or nothing for no marker"
        ) from None
    j = next((j for j, v in enumerate(values) if math.isinf(v) or (j < 2 and math.isnan(v))), None)
    if j is not None:
        raise ThrowFileError(
            f"{path} line {number} column {j + 1}: {cells[j].strip() or 'empty'} is not a "
            "finite number; every frame needs its frame number and time"
        )
    return values


def _is_number(cell: str) -> bool:
    try:
        float(cell or "0")
    except ValueError:
        return False
    return True


def _check_times(path: Path, t_s: np.ndarray, numbers: list[int], rate_hz: float) -> None:
    """Refuse times that do not increase, or frames not 1/FREQUENCY apart (median)."""
    back = np.flatnonzero(np.diff(t_s) <= 0.0)
    if len(back):
        k = int(back[0]) + 1
        raise ThrowFileError(
            f"{path} line {numbers[k]}: time {t_s[k]:g} s is not after the previous frame's "
            f"{t_s[k - 1]:g} s; frames must be in time order (export the recording again)"
        )
    if len(t_s) > 1:
        step_s = float(np.median(np.diff(t_s)))
        if abs(step_s * rate_hz - 1.0) > 0.05:
            raise ThrowFileError(
                f"{path}: FREQUENCY is {rate_hz:g} Hz but the frames are {step_s:.4g} s apart "
                f"({1.0 / step_s:.4g} Hz); correct FREQUENCY or the Time column [s]"
            )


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
    return flights_of(read_qualisys_tsv(path))


def flights_of(rec: Recording) -> list[Throw]:
    """Every free flight of a recording, in its frame [m], in order of start."""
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
