"""Real recorded throws: Qualisys motion-capture files to ball flights and throw files.

The recordings (``shared/data/mocap``, from Project-DeepBlue-Juggling/Jugglebot, "Mocap
Data/For Livestream 41", commit ef087fa4b3ba; its author's terms: "Feel free to do whatever
you want with this data!") hold fixed floor markers and unlabelled markers at 300 Hz, in
millimetres; which unlabelled slot holds which ball changes from frame to frame. This module
links the unlabelled points into tracks (nearest neighbour with a ballistic prediction),
cuts the tracks into free flights (segments a drag-free parabola fits within a few
millimetres), and places flights in the robot's scene with an explicit rigid transform.

Every number is bounded as it is read (`catchmap.reading.parse_float` names a refused cell):
the frame rate, the Time column, marker positions within `MAX_EXTENT_MM`; and so is the
work: a recording holds at most `MAX_FRAMES` frames and `MAX_MARKER_SAMPLES` unlabelled
marker positions, and long ones show their progress.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from catchmap.ball.throw import Throw
from catchmap.ball.throw_file import MAX_EXTENT_M, _shown, name_problem, os_problem
from catchmap.errors import ThrowFileError
from catchmap.files import read_regular
from catchmap.reading import parse_float

G = 9.81


MAX_TSV_BYTES = 256 * 2**20
"""Largest motion-capture file [bytes]: about half an hour at 300 Hz with 24 markers."""

MIN_RATE_HZ, MAX_RATE_HZ = 1.0, 100_000.0
"""Range of the frame rate [Hz] a FREQUENCY line may give; motion capture records at 50 Hz
or more."""

MAX_TIME_S = 1e6
"""Latest time [s] of the Time column (11 days); a recording lasts minutes."""

MAX_FRAME_NUMBER = 1e9
"""Largest frame number (a month at 300 Hz)."""

MAX_EXTENT_MM = 1000.0 * MAX_EXTENT_M
"""Largest |x|, |y| or |z| of a marker [mm]: what a throw file may hold, in millimetres."""

MAX_FRAMES = 1_000_000
"""Most frames a recording may hold (55 min at 300 Hz): linking costs about 50 µs a frame."""

MAX_MARKER_SAMPLES = 1_000_000
"""Most unlabelled marker positions (frames times the unlabelled markers seen in each) a
recording may hold: linking them into tracks costs 50 to 80 µs each among 100 markers in
every frame (the worst measured), so a recording is linked within a minute or so; the
recordings of ``shared/data/mocap`` hold at most 25,000."""

PROGRESS_SAMPLES = 50_000
"""From this many unlabelled marker slots times frames, `flights_of` shows its progress."""

_MIN_TRACK = 10
"""Fewest points of a track `link_tracks` returns; a flight needs more."""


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

    The Frame line names its columns: Frame, Time, then an x, y, z triplet per marker,
    ``<name> X``, ``<name> Y``, ``<name> Z``, the labelled markers (fixed ones) first and the
    unlabelled ones (name empty) after them; MARKER_NAMES, where given, names the labelled
    ones in the same order.

    Raises:
        ThrowFileError: one line naming the file (and the line) and the fix: a name that
            `catchmap.ball.throw_file.name_problem` refuses (not UTF-8 text, a control
            character), a path that cannot be read (missing, a folder, a name too long, a
            loop of symlinks), not a regular file or too large, no FREQUENCY or Frame line,
            a FREQUENCY that is not a number of [Hz] in [`MIN_RATE_HZ`, `MAX_RATE_HZ`] or
            disagrees with the Time column,
            marker columns that are not triplets or disagree with MARKER_NAMES, more than
            `MAX_FRAMES` frames or `MAX_MARKER_SAMPLES` unlabelled marker positions, no
            frame, a cell that is not a number or out of its range, a damaged row, or time
            not increasing.
    """
    path = Path(path)
    problem = name_problem(path)  # the file name names the recording's flights
    if problem:
        raise ThrowFileError(f"{_shown(path)}: {problem}")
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
        raise ThrowFileError(
            f"{_shown(path)}: not a Qualisys TSV file (no FREQUENCY or Frame line)"
        )
    rate_hz = _frequency(path, header["FREQUENCY"])
    labelled = _labelled_markers(path, start + 1, _cells(lines[start]), header)
    first = 2 + 3 * labelled
    data, numbers, notes = _frames(path, lines, start, first, ends_cleanly)
    _check_times(path, data[:, 1], numbers, rate_hz)
    k = (data.shape[1] - first) // 3
    points = data[:, first : first + 3 * k].reshape(len(data), k, 3) / 1000.0
    points[np.any(np.isnan(points), axis=2) | np.all(points == 0.0, axis=2)] = np.nan
    seen = int(np.count_nonzero(~np.isnan(points[..., 0])))
    if seen > MAX_MARKER_SAMPLES:
        raise ThrowFileError(
            f"{_shown(path)}: {seen:,} unlabelled marker positions are more than the "
            f"{MAX_MARKER_SAMPLES:,} one recording may hold (linking them into tracks would "
            "take minutes); cut the recording into parts or export fewer markers"
        )
    return Recording(path.stem, data[:, 1], points, rate_hz, tuple(notes))


def _tsv_lines(path: Path) -> tuple[list[str], bool]:
    """The file's lines, and whether its last line is whole (ends with a line break)."""
    try:
        text = read_regular(path, MAX_TSV_BYTES, ThrowFileError).decode("utf-8-sig")
    except OSError as exc:  # missing, a folder, a name too long, a loop of symlinks...
        raise ThrowFileError(f"{_shown(path)}: {os_problem(exc)}") from None
    except UnicodeDecodeError as exc:
        raise ThrowFileError(
            f"{_shown(path)}: not UTF-8 text (byte {exc.start}); export it again as TSV"
        ) from None
    return text.splitlines(), text.endswith(("\n", "\r"))


def _frequency(path: Path, value: str) -> float:
    """The frame rate [Hz] of a FREQUENCY line's value, checked."""
    return parse_float(
        value.strip(),
        f"{_shown(path)}: FREQUENCY",
        MIN_RATE_HZ,
        MAX_RATE_HZ,
        ThrowFileError,
        "write the frame rate in [Hz] alone, as Qualisys does ('FREQUENCY<tab>300')",
    )


def _labelled_markers(path: Path, number: int, columns: list[str], header: dict) -> int:
    """How many labelled markers lead the Frame line's triplets, checked against the
    triplets' names and MARKER_NAMES."""
    where = f"{_shown(path)} line {number}"
    again = "export the recording again"
    if [c.strip() for c in columns[:2]] != ["Frame", "Time"] or (len(columns) - 2) % 3:
        raise ThrowFileError(
            f"{where}: the Frame line has {len(columns)} columns, not Frame, Time and whole "
            f"x, y, z triplets; {again}"
        )
    names = []
    for c in range(2, len(columns), 3):
        triplet = columns[c : c + 3]
        stems = {cell[:-1].strip() for cell in triplet}
        if [cell[-1:] for cell in triplet] != ["X", "Y", "Z"] or len(stems) != 1:
            raise ThrowFileError(
                f"{where} columns {c + 1}-{c + 3}: {_listed(triplet)} are not one marker's "
                f"'<name> X', '<name> Y', '<name> Z'; {again}"
            )
        names.append(stems.pop())
    labelled = next((k for k, name in enumerate(names) if not name), len(names))
    if any(names[labelled:]):
        name = next(name for name in names[labelled:] if name)
        raise ThrowFileError(
            f"{where}: labelled marker {name[:40]!r} comes after unlabelled ones; the labelled "
            f"markers lead the triplets, {again}"
        )
    if "MARKER_NAMES" in header:
        listed = [c.strip() for c in header["MARKER_NAMES"].split("\t") if c.strip()]
        if listed != names[:labelled]:
            raise ThrowFileError(
                f"{_shown(path)}: MARKER_NAMES lists {_listed(listed)} but the Frame line's "
                f"labelled markers are {_listed(names[:labelled])}; the header and the columns "
                f"must agree, {again}"
            )
    return labelled


def _listed(texts: list[str]) -> str:
    """A few names for a message, quoted and cut short: ``['a', 'b', … (12)]``."""
    shown = ", ".join(repr(t[:40]) for t in texts[:4])
    return f"[{shown}, … ({len(texts)})]" if len(texts) > 4 else f"[{shown}]"


def _frames(path: Path, lines: list[str], start: int, first: int, ends_cleanly: bool):
    """The frames' cells after the Frame line, shape (n, width) with NaN for empty cells;
    the line number of each; notes on a cut last row."""
    width = len(_cells(lines[start]))
    body = [(n, line) for n, line in enumerate(lines[start + 1 :], start + 2) if line.strip()]
    if not body:
        raise ThrowFileError(
            f"{_shown(path)}: has a Frame line but no frames; export it with its data"
        )
    if len(body) > MAX_FRAMES:
        raise ThrowFileError(
            f"{_shown(path)}: {len(body):,} frames are more than the {MAX_FRAMES:,} one "
            "recording may hold; cut the recording into parts"
        )
    rows, numbers, notes = [], [], []
    for number, line in body:
        cells = _cells(line)
        whole = len(cells) >= first and (len(cells) - first) % 3 == 0
        if len(cells) > width:
            raise ThrowFileError(
                f"{_shown(path)} line {number}: {len(cells)} cells but the Frame line names "
                f"{width} columns; the row is damaged, export the recording again"
            )
        if number == body[-1][0] and not (whole and ends_cleanly):
            notes.append(f"{_shown(path)} line {number}: the last frame is cut mid-row; dropped")
            continue
        if not whole:
            raise ThrowFileError(
                f"{_shown(path)} line {number}: {len(cells)} cells, not frame, time and whole "
                "x, y, z triplets; the row is damaged, export the recording again"
            )
        rows.append(_values(path, number, cells) + [math.nan] * (width - len(cells)))
        numbers.append(number)
    if not rows:
        raise ThrowFileError(f"{_shown(path)}: holds no complete frame; export it with its data")
    data = np.array(rows)
    far = np.abs(data[:, 2:]) > MAX_EXTENT_MM  # NaN (no marker) is not far
    if far.any():
        r, j = np.argwhere(far)[0]
        cell = _cells(lines[numbers[r] - 1])[j + 2]
        _cell(path, numbers[r], j + 2, cell)
    return data, numbers, notes


def _cells(line: str) -> list[str]:
    """A TSV line's cells, the empty ones at its end dropped."""
    cells = line.split("\t")
    while cells and not cells[-1].strip():
        cells.pop()
    return cells


_COLUMNS = (
    (0.0, MAX_FRAME_NUMBER, "every frame needs its frame number and time"),
    (0.0, MAX_TIME_S, "the Time column holds [s] since the recording started"),
    (-MAX_EXTENT_MM, MAX_EXTENT_MM, "a cell holds a marker coordinate in [mm], or nothing"),
)
"""Range and fix of a row's cells: frame number, time [s], marker coordinates [mm]."""


def _values(path: Path, number: int, cells: list[str]) -> list[float]:
    """A row's numbers, NaN for an empty cell (or NaN) of a marker; frame and time finite
    and within their ranges (the markers' are checked over all rows at once)."""
    try:
        values = [float(c) if c.strip() else math.nan for c in cells]
    except ValueError:
        values = []
    if (
        len(values) != len(cells)
        or not 0.0 <= values[0] <= MAX_FRAME_NUMBER
        or not 0.0 <= values[1] <= MAX_TIME_S
        or any(math.isinf(v) for v in values)
    ):
        j = next(j for j, c in enumerate(cells) if not _readable(j, c))
        _cell(path, number, j, cells[j])
    return values


def _readable(j: int, cell: str) -> bool:
    """Whether cell ``j`` of a row reads within its column's range (see `_COLUMNS`)."""
    low, high, _ = _COLUMNS[min(j, 2)]
    try:
        value = float(cell) if cell.strip() else math.nan
    except ValueError:
        return False
    return low <= value <= high or (j >= 2 and math.isnan(value))


def _cell(path: Path, number: int, j: int, cell: str) -> None:
    """Refuse cell ``j`` (0-based) of line ``number``: one line naming it, from
    `catchmap.reading.parse_float` for a cell that is written."""
    where = f"{_shown(path)} line {number} column {j + 1}"
    low, high, fix = _COLUMNS[min(j, 2)]
    if not cell.strip():
        raise ThrowFileError(f"{where}: empty is not a finite number; {fix}")
    parse_float(cell.strip(), where, low, high, ThrowFileError, fix)
    raise ThrowFileError(f"{where}: {cell.strip()[:40]!r} cannot be read; {fix}")


def _check_times(path: Path, t_s: np.ndarray, numbers: list[int], rate_hz: float) -> None:
    """Refuse times that do not increase, or frames not 1/FREQUENCY apart (median)."""
    back = np.flatnonzero(np.diff(t_s) <= 0.0)
    if len(back):
        k = int(back[0]) + 1
        raise ThrowFileError(
            f"{_shown(path)} line {numbers[k]}: time {t_s[k]:g} s is not after the previous "
            f"frame's {t_s[k - 1]:g} s; frames must be in time order (export the recording "
            "again)"
        )
    if len(t_s) > 1:
        step_s = float(np.median(np.diff(t_s)))
        if abs(step_s * rate_hz - 1.0) > 0.05:
            raise ThrowFileError(
                f"{_shown(path)}: FREQUENCY is {rate_hz:g} Hz but the frames are "
                f"{step_s:.4g} s apart ({1.0 / step_s:.4g} Hz); correct FREQUENCY or the Time "
                "column [s]"
            )


def link_tracks(
    rec: Recording, gate_m: float = 0.12, max_gap: int = 15, progress: bool = False
) -> list[np.ndarray]:
    """Tracks of unlabelled points: arrays (n, 3) over the recording's frames, NaN where the
    track has no point. Nearest neighbour to a ballistic prediction, within ``gate_m`` [m]
    (times the square root of the frames since the track's last point, at most ``max_gap``).

    The tracks claim points in the order they were started, each the nearest point left
    within its gate; the distances from every track to every point of a frame are computed
    at once, so a frame costs one array operation and a step per track that has a point in
    its gate, not a step per track and point."""
    dt = 1.0 / rec.rate_hz
    n = len(rec.t_s)
    present = np.all(np.isfinite(rec.points), axis=2)
    # The live tracks, in the order they were started: position [m], velocity [m/s], last
    # frame, and their points (frame, position); ended tracks long enough to keep in `ended`.
    p_last, v_last = np.empty((0, 3)), np.empty((0, 3))
    last = np.empty(0, dtype=int)
    started: list[int] = []
    points: list[list] = []
    ended: list[tuple[int, list]] = []
    count = 0
    frames = range(n)
    if progress:
        from tqdm import tqdm

        frames = tqdm(frames, desc=f"{rec.name}: linking markers", unit="frame", leave=False)
    for f in frames:
        pts = rec.points[f][present[f]]
        if not len(pts) and not len(last):
            continue
        used = np.zeros(len(pts), dtype=bool)
        if len(last):
            gap = f - last
            pred = p_last + v_last * gap[:, None] * dt
            pred[:, 2] += -0.5 * G * (gap * dt) ** 2
            claimed = _claimed(pts, pred, gate_m * np.maximum(1, gap) ** 0.5, used)
            for i in np.flatnonzero(claimed >= 0):
                j = claimed[i]
                v_last[i] = (pts[j] - p_last[i]) / (gap[i] * dt)
                p_last[i], last[i] = pts[j], f
                points[i].append((f, pts[j]))
            alive = (claimed >= 0) | (gap <= max_gap)
            for i in np.flatnonzero(~alive):
                if len(points[i]) >= _MIN_TRACK:
                    ended.append((started[i], points[i]))
            keep = np.flatnonzero(alive)
            p_last, v_last, last = p_last[keep], v_last[keep], last[keep]
            started = [started[i] for i in keep]
            points = [points[i] for i in keep]
        new = pts[~used]
        p_last = np.concatenate([p_last, new])
        v_last = np.concatenate([v_last, np.zeros((len(new), 3))])
        last = np.concatenate([last, np.full(len(new), f)])
        started += range(count, count + len(new))
        points += [[(f, p)] for p in new]
        count += len(new)
    ended += [(k, ps) for k, ps in zip(started, points, strict=True) if len(ps) >= _MIN_TRACK]
    out = []
    for _, track_points in sorted(ended, key=lambda e: e[0]):
        arr = np.full((n, 3), np.nan)
        for f, p in track_points:
            arr[f] = p
        out.append(arr)
    return out


def _claimed(pts: np.ndarray, pred: np.ndarray, gate: np.ndarray, used: np.ndarray) -> np.ndarray:
    """The point each track claims, in the tracks' order: the nearest of ``pts`` [m] (k, 3)
    to its prediction ``pred`` [m] (a, 3) within its ``gate`` [m] (a,) that no earlier track
    claimed (-1: none), shape (a,); ``used`` (k,) marks the points claimed."""
    dist = np.linalg.norm(pts[None, :, :] - pred[:, None, :], axis=2)
    near = dist < gate[:, None]
    claimed = np.full(len(pred), -1)
    for i in np.flatnonzero(near.any(axis=1)):
        free = near[i] & ~used
        if free.any():
            claimed[i] = np.argmin(np.where(free, dist[i], np.inf))
            used[claimed[i]] = True
    return claimed


def _parabola_rms(t: np.ndarray, p: np.ndarray) -> float:
    """RMS gap of the best drag-free flight (x, y linear; z with −g t²/2) [m]."""
    A = np.column_stack([np.ones_like(t), t])
    target = p.copy()
    target[:, 2] += 0.5 * G * t**2
    coef, *_ = np.linalg.lstsq(A, target, rcond=None)
    return float(np.sqrt(np.mean((A @ coef - target) ** 2)))


def _fits(t: np.ndarray, p: np.ndarray, i: int, ends: np.ndarray, rms_m: float) -> np.ndarray:
    """Whether `_parabola_rms` of samples ``[i, e)`` of ``t`` [s] (n,) and ``p`` [m] (n, 3) is
    at most ``rms_m`` [m], for each end ``e`` of ``ends`` (increasing, >= i + 2), shape
    (len(ends),).

    The residuals of every run from ``i`` come at once from running sums (relative to sample
    ``i``, where the fit of the line absorbs ``t_i``'s share of g t²/2); a run whose sum is
    within its rounding bound of the threshold is fitted by `_parabola_rms` itself, so each
    answer is `_parabola_rms`'s."""
    x = t[i : ends[-1]] - t[i]
    y = p[i : ends[-1]] - p[i]
    y[:, 2] += 0.5 * G * x**2
    k = ends - i - 1
    n = (k + 1).astype(float)
    sx, sxx = np.cumsum(x)[k], np.cumsum(x * x)[k]
    sy, syy = np.cumsum(y, axis=0)[k], np.cumsum(y * y, axis=0)[k]
    sxy = np.cumsum(x[:, None] * y, axis=0)[k]
    vxx = sxx - sx**2 / n
    vxy = sxy - sx[:, None] * sy / n[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        rss = np.sum(syy - sy**2 / n[:, None] - vxy**2 / vxx[:, None], axis=1)
        # Rounding in sums of n terms: n ε times their magnitude, more where x is lopsided.
        slack = 32.0 * n * np.finfo(float).eps * np.sum(syy, axis=1) * (1.0 + sxx / vxx)
    limit = 3.0 * n * rms_m**2
    fits = rss <= limit
    clear = (vxx > 0.0) & (np.abs(rss - limit) > slack)  # False where anything is NaN
    for m in np.flatnonzero(~clear):
        fits[m] = _parabola_rms(t[i : ends[m]], p[i : ends[m]]) <= rms_m
    return fits


def _hopeless(
    t: np.ndarray, p: np.ndarray, breaks: np.ndarray, rms_m: float, min_duration_s: float
) -> np.ndarray:
    """For each start i, whether no run from it can be a flight of ``min_duration_s``: its
    shortest such run, samples [i, E) with E - 1 the first sample ``min_duration_s`` on,
    runs past the track, is cut by a gap (the growth's stop, from i + 10, before E), or
    (E beyond the first ten) misfits the parabola beyond rounding's doubt. The growth of a
    run from i tests every end up to E in turn, so it would stop before E: the start is
    rejected either way. Shape (len(t),)."""
    n = len(t)
    out = np.ones(n, dtype=bool)
    if n < 11:
        return out
    e = np.searchsorted(t, t + min_duration_s)  # t[e] >= t_i + d, as far as rounding says
    e = np.minimum(e, n - 1)
    starts = np.arange(n)
    e += (t[e] - t < min_duration_s) & (e < n - 1)  # the exact test, one sample either way
    back = np.maximum(e - 1, starts)
    e -= (t[back] - t >= min_duration_s) & (back > starts)
    reached = t[e] - t >= min_duration_s
    end = e + 1  # the run [i, end) holds the first sample min_duration_s on
    cut = np.searchsorted(breaks, starts + 10)
    stop = np.append(breaks, n)[cut]  # the growth's stop from i + 10: a gap, or the end
    # Where the first ten already last long enough, their own fit decides: not passed over.
    out[reached & (stop >= end) & (end <= starts + 10)] = False
    # Only where the growth tests `end` itself (beyond the first ten) is its misfit decisive.
    open_ = reached & (stop >= end) & (end > starts + 10)
    # In chunks of about 2^18 window samples (a few MB of work arrays at any frame rate).
    todo = np.flatnonzero(open_)
    width = int(np.max(end[todo] - todo)) if len(todo) else 1
    per_chunk = max(1, (1 << 18) // width)
    for k in range(0, len(todo), per_chunk):
        chunk = todo[k : k + per_chunk]
        out[chunk] = _misfit_by_far(t, p, chunk, end[chunk], rms_m)
    return out


def _misfit_by_far(t, p, starts, ends, rms_m) -> np.ndarray:
    """For runs [starts[k], ends[k]): whether the parabola misfits beyond any doubt, the
    residual over `_fits`'s bound by more than four times its rounding slack (NaN: False);
    the same sums, padded to the longest run."""
    width = int(np.max(ends - starts))
    index = starts[:, None] + np.arange(width)[None, :]
    inside = index < ends[:, None]
    index = np.minimum(index, len(t) - 1)
    x = np.where(inside, t[index] - t[starts][:, None], 0.0)
    y = np.where(inside[..., None], p[index] - p[starts][:, None, :], 0.0)
    y[..., 2] += np.where(inside, 0.5 * G * x**2, 0.0)
    n = inside.sum(axis=1).astype(float)
    sx, sxx = x.sum(axis=1), (x * x).sum(axis=1)
    sy, syy, sxy = y.sum(axis=1), (y * y).sum(axis=1), (x[..., None] * y).sum(axis=1)
    vxx = sxx - sx**2 / n
    with np.errstate(divide="ignore", invalid="ignore"):
        vxy = sxy - sx[:, None] * sy / n[:, None]
        rss = np.sum(syy - sy**2 / n[:, None] - vxy**2 / vxx[:, None], axis=1)
        # `_fits`'s rounding bound on these sums, four times: its own and this order's.
        slack = 4.0 * 32.0 * n * np.finfo(float).eps * np.sum(syy, axis=1) * (1.0 + sxx / vxx)
        return (vxx > 0.0) & (rss - 3.0 * n * rms_m**2 > slack)


def cut_flights(
    rec: Recording,
    track: np.ndarray,
    rms_m: float = 0.006,
    min_duration_s: float = 0.2,
    min_speed: float = 1.5,
) -> list[Throw]:
    """Free flights in a track: maximal runs that a drag-free parabola fits within ``rms_m``,
    at least ``min_duration_s`` long and faster than ``min_speed`` on average.

    From each start, the first ten valid samples must fit; the run then grows one sample at
    a time while the next sample is at most 15 frames on and the run still fits. The runs
    of one start are judged together (`_fits`), a few array operations instead of a fit
    per sample and start. A start whose shortest long-enough run clearly does not fit, or
    is cut by a gap, is passed over at once (`_hopeless`: the growth would stop before it),
    so a track that is never a flight costs a few array operations, not a fit per start."""
    valid = np.where(np.all(np.isfinite(track), axis=1))[0]
    t_v, p_v = rec.t_s[valid], track[valid]
    breaks = np.flatnonzero(np.diff(valid) > 15) + 1  # j with valid[j] - valid[j - 1] > 15
    hopeless = _hopeless(t_v, p_v, breaks, rms_m, min_duration_s)
    flights = []
    i = 0
    while i < len(valid) - 10:
        j = i + 10
        if hopeless[i] or not _fits(t_v, p_v, i, np.array([j]), rms_m)[0]:
            i += 1
            continue
        after = np.searchsorted(breaks, j)
        stop = int(breaks[after]) if after < len(breaks) else len(valid)
        size = 32
        while j < stop:
            ends = np.arange(j + 1, min(stop, j + size) + 1)
            misfit = np.flatnonzero(~_fits(t_v, p_v, i, ends, rms_m))
            if len(misfit):
                j += int(misfit[0])
                break
            j, size = j + len(ends), 2 * size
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


def flights_of(rec: Recording, progress: bool | None = None) -> list[Throw]:
    """Every free flight of a recording, in its frame [m], in order of start.

    Args:
        progress: show progress bars (tqdm, on standard error) while linking and cutting;
            None: for a recording of at least `PROGRESS_SAMPLES` unlabelled marker samples.
    """
    if progress is None:
        progress = rec.points.shape[0] * rec.points.shape[1] >= PROGRESS_SAMPLES
    tracks = link_tracks(rec, progress=progress)
    if progress:
        from tqdm import tqdm

        tracks = tqdm(tracks, desc=f"{rec.name}: cutting flights", unit="track", leave=False)
    flights = []
    for track in tracks:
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
