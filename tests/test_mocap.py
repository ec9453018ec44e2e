"""Real recorded throws: the Qualisys reader, flight cutting, placement, prediction."""

import os
import re
from pathlib import Path

import numpy as np
import pytest

from catchmap.__main__ import main
from catchmap.arm.robot import Robot
from catchmap.ball.flight import flight_states
from catchmap.ball.mocap import (
    _parabola_rms,
    cut_flights,
    flights_in,
    flights_of,
    link_tracks,
    place_toward,
    prediction_errors,
    read_qualisys_tsv,
)
from catchmap.ball.throw_file import read_throws
from catchmap.errors import ThrowFileError
from catchmap.files import MARKER
from catchmap.mapping.mapping import Mapping
from catchmap.mapping.trace import trace_throw
from hostile import changed, one_line_refusal, run_in_process, snapshot

DATA = Path(__file__).parent / "data" / "mocap_one_throw.tsv"


def test_reader_finds_the_unlabelled_ball_in_metres():
    rec = read_qualisys_tsv(DATA)
    assert rec.rate_hz == 300.0
    present = np.isfinite(rec.points[:, :, 0])
    assert present.any()
    z = rec.points[..., 2][present]
    assert 0.0 < np.max(z) < 3.0, "millimetres converted to metres"


def test_the_throw_is_cut_as_one_free_flight():
    (flight,) = flights_in(DATA)
    assert 0.5 < flight.t_s[-1] < 0.9
    # Replayed as given: the flight's states pass through every valid sample, unrefitted.
    states = flight_states(flight)
    valid = np.all(np.isfinite(flight.p_world), axis=1)
    on_grid = np.isin(np.round(states.t_s, 9), np.round(flight.t_s[valid], 9))
    assert on_grid.sum() >= 2
    for k in np.flatnonzero(on_grid):
        j = int(np.argmin(np.abs(flight.t_s - states.t_s[k])))
        np.testing.assert_allclose(states.p[k], flight.p_world[j], atol=1e-9)
    assert 2.0 < np.median(np.linalg.norm(states.v, axis=1)) < 10.0


def test_estimator_predicts_a_real_flight_100_ms_ahead():
    errors = prediction_errors(flights_in(DATA))
    assert len(errors) > 50
    assert np.median(errors) < 0.01


def test_placement_is_rigid_and_brings_the_flight_to_the_arm():
    (flight,) = flights_in(DATA)
    target = np.array([0.6, 0.0, 1.1])
    placement = place_toward(flight, target)
    np.testing.assert_allclose(placement.R.T @ placement.R, np.eye(3), atol=1e-12)
    moved = placement.apply(flight)
    gaps = np.linalg.norm(np.diff(moved.p_world, axis=0), axis=1)
    np.testing.assert_allclose(gaps, np.linalg.norm(np.diff(flight.p_world, axis=0), axis=1))
    # It passes the target, or straight above it when raised to start off the floor.
    k = int(np.argmin(np.linalg.norm(moved.p_world[:, :2] - target[:2], axis=1)))
    np.testing.assert_allclose(moved.p_world[k, :2], target[:2], atol=1e-9)
    assert moved.p_world[k, 2] >= target[2] - 1e-9
    assert np.min(moved.p_world[:, 2]) >= 0.3 - 1e-9
    assert moved.p_world[-1, 0] < moved.p_world[0, 0], "it now flies toward the arm (-x)"
    trace = trace_throw(Mapping(Robot()), flight_states(moved))
    assert trace.monotonic


def test_mocap_command_writes_raw_and_placed_throws(tmp_path, capsys):
    assert main(["mocap", str(DATA), "--out", str(tmp_path)]) == 0
    assert len(read_throws(tmp_path / "raw")) == 1
    (placed,) = read_throws(tmp_path / "placed")
    assert "placed" in placed.name
    assert "prediction 100 ms ahead" in capsys.readouterr().out


def test_a_file_that_is_not_qualisys_is_refused(tmp_path):
    bad = tmp_path / "x.tsv"
    bad.write_text("hello\tworld\n")
    with pytest.raises(ThrowFileError, match="not a Qualisys TSV file"):
        read_qualisys_tsv(bad)
    assert main(["mocap", str(bad), "--out", str(tmp_path / "o")]) == 1


def _lines() -> list[str]:
    return DATA.read_text(encoding="utf-8").splitlines()


def _frame_line() -> int:
    """Index of the ``Frame`` line in DATA."""
    return next(i for i, line in enumerate(_lines()) if line.startswith("Frame\t"))


def _write(path: Path, lines: list[str], end: str = "\n") -> Path:
    path.write_text("\n".join(lines) + end, encoding="utf-8")
    return path


def _with_header(key: str, value: str) -> list[str]:
    return [f"{key}\t{value}" if line.startswith(f"{key}\t") else line for line in _lines()]


def _with_cell(row: int, column: int, text: str) -> list[str]:
    """DATA with one cell of data row ``row`` (0-based after the Frame line) replaced."""
    lines = _lines()
    i = _frame_line() + 1 + row
    cells = lines[i].split("\t")
    cells[column] = text
    lines[i] = "\t".join(cells)
    return lines


@pytest.mark.parametrize(
    ("lines", "pattern"),
    [
        (_lines()[: _frame_line() + 1], r"has a Frame line but no frames"),
        (
            _with_header("FREQUENCY", "300 Hz"),
            r"FREQUENCY: '300 Hz' is not a number; write the frame rate in \[Hz\] alone",
        ),
        (
            _with_header("FREQUENCY", "0"),
            r"FREQUENCY: '0' is not a finite number in \[1, 100000\]; write the frame rate",
        ),
        (_with_header("FREQUENCY", "nan"), r"FREQUENCY: 'nan' is not a finite number"),
        (
            _with_header("FREQUENCY", "30"),
            r"FREQUENCY is 30 Hz but the frames are 0.00333 s apart \(300(\.\d)? Hz\)",
        ),
        (
            _with_cell(5, 21, "12,5"),
            rf"line {_frame_line() + 7} column 22: '12,5' is not a number",
        ),
        (_with_cell(5, 1, ""), rf"line {_frame_line() + 7} column 2: empty is not a finite"),
        (
            _with_cell(5, 1, "0.1"),
            rf"line {_frame_line() + 7}: time 0.1 s is not after the previous frame's",
        ),
        (
            _with_cell(5, 1, _lines()[_frame_line() + 5].split("\t")[1]),
            rf"line {_frame_line() + 7}: time .* is not after",
        ),
        (
            _lines()[: _frame_line() + 6] + ["1\t2\t3"] + _lines()[_frame_line() + 7 :],
            rf"line {_frame_line() + 7}: 3 cells, not frame, time and whole x, y, z triplets",
        ),
        (
            _with_cell(5, 37, "1.0\t2.0\t3.0\t4.0"),
            rf"line {_frame_line() + 7}: 41 cells but the Frame line names 38 columns",
        ),
    ],
)
def test_a_broken_recording_is_refused_in_one_line(tmp_path, lines, pattern):
    bad = _write(tmp_path / "bad.tsv", lines)
    with pytest.raises(ThrowFileError, match=pattern) as info:
        read_qualisys_tsv(bad)
    assert str(info.value).startswith(str(bad)) and "\n" not in str(info.value)
    assert main(["mocap", str(bad), "--out", str(tmp_path / "out")]) == 1
    assert not (tmp_path / "out").exists(), "nothing written"


def test_a_fifo_is_refused_before_reading(tmp_path):
    fifo = tmp_path / "live.tsv"
    os.mkfifo(fifo)
    with pytest.raises(ThrowFileError, match=r"live.tsv: is not a regular file \(a FIFO\)"):
        read_qualisys_tsv(fifo)


def _same_flights(a, b) -> None:
    """The same flights, named after different files."""
    assert [f.name.rsplit("-", 1)[1] for f in a] == [f.name.rsplit("-", 1)[1] for f in b]
    for fa, fb in zip(a, b, strict=True):
        np.testing.assert_array_equal(fa.t_s, fb.t_s)
        np.testing.assert_array_equal(fa.p_world, fb.p_world)


def test_a_recording_cut_mid_row_keeps_every_complete_frame(tmp_path):
    whole, flights = read_qualisys_tsv(DATA), flights_in(DATA)
    assert len(flights) == 1
    text = DATA.read_text(encoding="utf-8")
    last = text.rstrip("\n").rsplit("\n", 1)[1]
    # Cut inside the last frame's unlabelled markers, then also inside a number.
    for keep in (len(last) - 30, len(last) - 2):
        cut = tmp_path / "cut.tsv"
        cut.write_text(text[: len(text) - 1 - len(last) + keep], encoding="utf-8")
        rec = read_qualisys_tsv(cut)
        assert len(rec.t_s) == len(whole.t_s) - 1
        np.testing.assert_array_equal(rec.points, whole.points[:-1])
        (note,) = rec.notes
        assert "the last frame is cut mid-row; dropped" in note
        _same_flights(flights_of(rec), flights)
    assert whole.notes == ()


def test_rows_ending_early_in_empty_marker_slots_lose_nothing(tmp_path):
    """An exporter may leave out the empty slots at a row's end: rows of unequal width."""
    lines = _lines()
    k = _frame_line()
    for i in range(k + 1, len(lines)):
        cells = lines[i].split("\t")
        while len(cells) > 20 and all(float(c) == 0.0 for c in cells[-3:]):
            cells = cells[:-3]
        lines[i] = "\t".join(cells)
    widths = {len(line.split("\t")) for line in lines[k + 1 :]}
    assert len(widths) > 1, "the rows now differ in width"
    short = _write(tmp_path / "short.tsv", lines)
    rec = read_qualisys_tsv(short)
    np.testing.assert_array_equal(rec.points, read_qualisys_tsv(DATA).points)
    _same_flights(flights_in(short), flights_in(DATA))


def test_target_is_checked_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["mocap", str(DATA), "--out", str(out), "--target", "nan", "0", "1"]) == 1
    assert "--target must be a point within 100 m" in capsys.readouterr().err
    assert not out.exists()


def test_a_rerun_replaces_the_earlier_run_and_refuses_files_it_did_not_write(tmp_path, capsys):
    out = tmp_path / "out"
    earlier = tmp_path / "earlier.tsv"
    earlier.write_bytes(DATA.read_bytes())
    assert main(["mocap", str(earlier), str(DATA), "--out", str(out)]) == 0
    assert len(read_throws(out / "raw")) == 2, "an earlier run with one flight more"
    assert main(["mocap", str(DATA), "--out", str(out)]) == 0
    assert [t.name for t in read_throws(out / "raw")] == ["mocap_one_throw-flight00"]
    leftovers = [p for p in tmp_path.rglob(".*") if p.name != MARKER]
    assert not leftovers, "no temporary folder left"
    (out / "placed" / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert main(["mocap", str(DATA), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "holds notes.txt, which catchmap did not write" in err and "\n" not in err.strip()
    assert (out / "placed" / "notes.txt").read_text() == "mine"
    assert [t.name for t in read_throws(out / "raw")] == ["mocap_one_throw-flight00"]


def _frame_cells(labelled: list[str], unlabelled: int) -> str:
    names = labelled + [""] * unlabelled
    return "\t".join(["Frame", "Time", *(f"{n} {axis}" for n in names for axis in "XYZ")])


def _recording_text(frames: int, markers: int, seed: int = 0, balls: int = 3) -> str:
    """A Qualisys TSV of ``markers`` unlabelled markers at 300 Hz [mm]: ``balls`` of them in
    flight, the others scattered anew each frame, slots shuffled, one in ten empty."""
    rng = np.random.default_rng(seed)
    p0 = rng.uniform(-1000.0, 1000.0, (balls, 3))
    v0 = np.column_stack([rng.uniform(-3000.0, 3000.0, (balls, 2)), np.full(balls, 4000.0)])
    lines = ["FREQUENCY\t300", "MARKER_NAMES\t", _frame_cells([], markers)]
    for f in range(frames):
        t = f / 300.0
        p = rng.uniform(-1500.0, 1500.0, (markers, 3))
        p[:balls] = p0 + v0 * t - [0.0, 0.0, 0.5 * 9810.0 * t**2]
        p = p[rng.permutation(markers)]
        p[rng.random(markers) < 0.1] = 0.0
        lines.append(f"{f + 1}\t{t:.5f}\t" + "\t".join(f"{v:.3f}" for v in p.ravel()))
    return "\n".join(lines) + "\n"


def _frequency_and_times(rate: str, scale: float) -> list[str]:
    """DATA with FREQUENCY ``rate`` and each frame's time ``scale`` times its index."""
    lines = _with_header("FREQUENCY", rate)
    k = _frame_line()
    for i in range(k + 1, len(lines)):
        cells = lines[i].split("\t")
        cells[1] = repr((i - k) * scale)
        lines[i] = "\t".join(cells)
    return lines


@pytest.mark.parametrize(
    ("lines", "pattern"),
    [
        # C6: the Time column agreeing with it, linking overflowed ((gap * dt) ** 2).
        (
            _frequency_and_times("1e-300", 1e300),
            r"FREQUENCY: '1e-300' is not a finite number in \[1, 100000\]",
        ),
        (
            _frequency_and_times("0.5", 2.0),
            r"FREQUENCY: '0.5' is not a finite number in \[1, 100000\]",
        ),
        (
            _with_cell(5, 21, "1e300"),
            rf"line {_frame_line() + 7} column 22: '1e300' is not a finite number in "
            r"\[-100000, 100000\]; a cell holds a marker coordinate in \[mm\], or nothing",
        ),
        (
            _with_cell(5, 1, "1e300"),
            rf"line {_frame_line() + 7} column 2: '1e300' is not a finite number in \[0, 1e\+06\]",
        ),
        (_with_cell(5, 0, "-1"), rf"line {_frame_line() + 7} column 1: '-1' is not a finite"),
    ],
)
def test_numbers_beyond_their_bounds_are_refused_in_one_line(tmp_path, capsys, lines, pattern):
    bad = _write(tmp_path / "bad.tsv", lines)
    with pytest.raises(ThrowFileError, match=pattern) as info:
        read_qualisys_tsv(bad)
    assert str(info.value).startswith(str(bad)) and "\n" not in str(info.value)
    before = snapshot(tmp_path)
    status, _, err = run_in_process(["mocap", str(bad), "--out", str(tmp_path / "out")], capsys)
    assert status == 1 and str(info.value) in one_line_refusal(err, "mocap")
    assert changed(before, snapshot(tmp_path)) == []


_NAMES = [f"base_{k}" for k in range(1, 7)]


def _with_frame_line(line: str) -> list[str]:
    lines = _lines()
    lines[_frame_line()] = line
    return lines


@pytest.mark.parametrize(
    ("lines", "pattern"),
    [
        (
            _with_header("MARKER_NAMES", "\t".join([*_NAMES, "base_7"])),
            r"MARKER_NAMES lists \['base_1', 'base_2', 'base_3', 'base_4', … \(7\)\] but the "
            r"Frame line's labelled markers are \['base_1', .* … \(6\)\]; the header and the "
            r"columns must agree, export the recording again",
        ),
        (_with_header("MARKER_NAMES", "\t".join(_NAMES[:5])), r"MARKER_NAMES lists .* \(5\)\]"),
        (
            _with_header("MARKER_NAMES", "\t".join(["floor", *_NAMES[1:]])),
            r"MARKER_NAMES lists \['floor', ",
        ),
        (
            _with_frame_line(_frame_cells(_NAMES, 6).replace("base_2 Z", "base_3 Z")),
            rf"line {_frame_line() + 1} columns 6-8: \['base_2 X', 'base_2 Y', 'base_3 Z'\] are "
            r"not one marker's '<name> X', '<name> Y', '<name> Z'",
        ),
        (
            _with_frame_line(_frame_cells(_NAMES[:5], 1) + "\tbase_6 X\tbase_6 Y\tbase_6 Z"),
            r"labelled marker 'base_6' comes after unlabelled ones",
        ),
        (
            _with_frame_line(_frame_cells(_NAMES, 6).replace("Time", "Time\tStatus")),
            r"the Frame line has 39 columns, not Frame, Time and whole x, y, z triplets",
        ),
    ],
)
def test_marker_names_that_disagree_with_the_columns_are_refused(tmp_path, lines, pattern):
    """W4: a sixth name too many took an unlabelled ball's slot for a fixed marker."""
    bad = _write(tmp_path / "bad.tsv", lines)
    with pytest.raises(ThrowFileError, match=pattern) as info:
        read_qualisys_tsv(bad)
    assert str(info.value).startswith(str(bad)) and "\n" not in str(info.value)


def test_the_frame_line_names_the_labelled_markers_without_marker_names(tmp_path):
    lines = [line for line in _lines() if not line.startswith("MARKER_NAMES\t")]
    rec = read_qualisys_tsv(_write(tmp_path / "no_names.tsv", lines))
    np.testing.assert_array_equal(rec.points, read_qualisys_tsv(DATA).points)


def _linked_pairwise(rec, gate_m=0.12, max_gap=15):
    """The linking as it was: every live track against every point, one pair at a time."""
    dt = 1.0 / rec.rate_hz
    n = len(rec.t_s)
    tracks = []
    for f in range(n):
        pts = [p for p in rec.points[f] if np.all(np.isfinite(p))]
        used = set()
        for tr in tracks:
            if not tr["alive"]:
                continue
            gap = f - tr["last"]
            pred = tr["p"] + tr["v"] * gap * dt + np.array([0, 0, -0.5 * 9.81 * (gap * dt) ** 2])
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
        if len(tr["frames"]) >= 10:
            arr = np.full((n, 3), np.nan)
            for f, p in tr["frames"]:
                arr[f] = p
            out.append(arr)
    return out


def _cut_one_fit_at_a_time(rec, track, rms_m=0.006, min_duration_s=0.2, min_speed=1.5):
    """The flight cutting as it was: a least-squares fit per sample and start."""
    valid = np.where(np.all(np.isfinite(track), axis=1))[0]
    cuts, i = [], 0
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
        t = rec.t_s[valid[i] : valid[j - 1] + 1]
        speed = np.linalg.norm(track[valid[j - 1]] - track[valid[i]]) / max(t[-1] - t[0], 1e-9)
        if t[-1] - t[0] >= min_duration_s and speed >= min_speed:
            cuts.append((valid[i], valid[j - 1]))
            i = j
        else:
            i += 1
    return cuts


@pytest.fixture(scope="module")
def crowded(tmp_path_factory):
    """Three balls among 30 unlabelled markers, 100 frames."""
    path = tmp_path_factory.mktemp("crowded") / "crowded.tsv"
    path.write_text(_recording_text(100, 30, seed=3), encoding="utf-8")
    return read_qualisys_tsv(path)


@pytest.mark.parametrize("which", ["data", "crowded"])
def test_linking_and_cutting_give_what_pair_by_pair_gave(crowded, which):
    rec = read_qualisys_tsv(DATA) if which == "data" else crowded
    tracks = link_tracks(rec)
    reference = _linked_pairwise(rec)
    assert len(tracks) == len(reference) > 0
    for a, b in zip(tracks, reference, strict=True):
        np.testing.assert_array_equal(a, b)
    n_flights = 0
    for track in tracks:
        flights = cut_flights(rec, track)
        expected = [(b - a + 1, track[a].tolist()) for a, b in _cut_one_fit_at_a_time(rec, track)]
        assert [(len(f.t_s), f.p_world[0].tolist()) for f in flights] == expected
        n_flights += len(flights)
    assert n_flights >= 1


def test_fits_answer_as_the_least_squares_fit_does_even_at_the_threshold():
    from catchmap.ball.mocap import _fits

    rng = np.random.default_rng(7)
    t = np.arange(200) / 300.0 + 5.0
    p = np.column_stack([1.0 + 2.0 * t, 0.5 * t, 3.0 * t - 4.905 * t**2])
    p += rng.normal(0.0, 0.004, p.shape)
    ends = np.arange(12, 201)
    exact = np.array([_parabola_rms(t[2:e], p[2:e]) for e in ends])
    for rms_m in (0.003, 0.004, float(exact[50]), float(np.nextafter(exact[50], 0.0))):
        np.testing.assert_array_equal(_fits(t, p, 2, ends, rms_m), exact <= rms_m)


def test_linking_a_crowded_recording_costs_one_distance_array_a_frame(crowded, monkeypatch):
    """H5: 100 unlabelled markers took 0.35 s a frame, a distance per track and point."""
    calls = []
    norm = np.linalg.norm
    monkeypatch.setattr(np.linalg, "norm", lambda *a, **k: calls.append(1) or norm(*a, **k))
    link_tracks(crowded)
    assert len(calls) <= len(crowded.t_s)


def test_a_recording_beyond_the_work_bound_is_refused_in_one_line(tmp_path, monkeypatch):
    import catchmap.ball.mocap as mocap

    path = tmp_path / "crowd.tsv"
    path.write_text(_recording_text(30, 100), encoding="utf-8")
    monkeypatch.setattr(mocap, "MAX_MARKER_SAMPLES", 2000)
    with pytest.raises(ThrowFileError) as info:
        read_qualisys_tsv(path)
    assert re.fullmatch(
        rf"{re.escape(str(path))}: 2,\d\d\d unlabelled marker positions are more than the "
        r"2,000 one recording may hold \(linking them into tracks would take minutes\); cut "
        r"the recording into parts or export fewer markers",
        str(info.value),
    )
    monkeypatch.setattr(mocap, "MAX_FRAMES", 20)
    with pytest.raises(ThrowFileError, match=r"30 frames are more than the 20 one recording"):
        read_qualisys_tsv(path)


def test_a_long_recording_shows_its_progress(crowded, capsys, monkeypatch):
    import catchmap.ball.mocap as mocap

    flights_of(crowded)
    assert "linking markers" not in capsys.readouterr().err
    monkeypatch.setattr(mocap, "PROGRESS_SAMPLES", 100)
    flights_of(crowded)
    err = capsys.readouterr().err
    assert "crowded: linking markers" in err and "crowded: cutting flights" in err


def _mocap_refusal(capsys, folder: Path, path: Path) -> str:
    """``mocap path --out folder/out``: refused in one line, status 1, nothing changed."""
    before = snapshot(folder)
    status, _, err = run_in_process(["mocap", str(path), "--out", str(folder / "out")], capsys)
    assert status == 1, err
    assert changed(before, snapshot(folder)) == []
    return one_line_refusal(err, "mocap")


@pytest.mark.parametrize(
    ("make", "fix"),
    [
        (lambda d: d / ("x" * 300 + ".tsv"), "longer than the file system allows"),
        (lambda d: d / ("x" * 300) / "a.tsv", "longer than the file system allows"),
        (lambda d: (d / "loop.tsv").symlink_to("loop.tsv") or d / "loop.tsv", "symlinks loop"),
        (
            lambda d: _write(d / "plain.tsv", _lines()) / "a.tsv",
            "a part of the path is a file, not a folder",
        ),
    ],
    ids=["long file", "long folder", "loop", "file as folder"],
)
def test_a_path_the_system_cannot_look_at_is_refused_with_its_fix(tmp_path, capsys, make, fix):
    """ENAMETOOLONG, ELOOP, ENOTDIR were all 'cannot read motion-capture file (...); check
    the path'; each now says what is wrong and how to fix it."""
    path = make(tmp_path)
    line = _mocap_refusal(capsys, tmp_path, path)
    assert line.startswith(f"catchmap mocap: error: {path}: cannot be read (") and fix in line


def test_a_recording_name_that_is_not_utf8_is_refused_before_reading(tmp_path, capsys):
    """'bad\\xff.tsv' named its flights 'bad\\udcff-flight00', whose throw file
    write_atomic could not encode: a UnicodeEncodeError traceback after all the work."""
    bad = Path(os.fsdecode(os.path.join(os.fsencode(tmp_path), b"bad\xff.tsv")))
    _write(bad, _lines())
    line = _mocap_refusal(capsys, tmp_path, bad)
    assert line == (
        f"catchmap mocap: error: {str(bad)!r}: the name is not valid UTF-8 text; rename it in UTF-8"
    )
    with pytest.raises(ThrowFileError, match=r"not valid UTF-8 text; rename it"):
        read_qualisys_tsv(bad)


@pytest.mark.parametrize("name", ["two\nlines.tsv", "cr\r.tsv", "sep\u2028.tsv", "nel\x85.tsv"])
def test_a_recording_name_with_a_control_character_is_refused(tmp_path, capsys, name):
    """A newline in the file name went into every flight's name and throw file name."""
    bad = _write(tmp_path / name, _lines())
    line = _mocap_refusal(capsys, tmp_path, bad)
    char = next(c for c in name if not c.isprintable())
    assert line == (
        f"catchmap mocap: error: {str(bad)!r}: the file name holds the control character "
        f"{char!r} (U+{ord(char):04X}), which would break the lines that name its throw; "
        "rename the file without it"
    )


def test_a_path_that_is_not_printable_is_quoted_in_every_message(tmp_path):
    """A folder's newline (allowed: it names no flight) stays inside one quoted line."""
    folder = tmp_path / "two\nlines"
    folder.mkdir()
    bad = _write(folder / "bad.tsv", _with_header("FREQUENCY", "abc"))
    with pytest.raises(ThrowFileError) as info:
        read_qualisys_tsv(bad)
    assert str(info.value).startswith(repr(str(bad)) + ": FREQUENCY")
    assert "\n" not in str(info.value)


def test_a_start_is_passed_over_only_where_its_run_could_not_be_a_flight(monkeypatch):
    """`_hopeless` skips starts whose shortest long-enough run misfits by far or is cut by
    a gap: on tracks that are never a flight (a still marker, a slow drift) and on flights
    with gaps and lengths at the borders, the flights are those of the unpruned cutting
    and of one fit at a time."""
    from types import SimpleNamespace

    from catchmap.ball import mocap

    rng = np.random.default_rng(11)
    t = np.arange(900) / 300.0 + rng.uniform(0, 2e-4, 900)  # jittered stamps
    still = np.array([0.5, 0.2, 0.03]) + rng.normal(0, 3e-4, (900, 3))
    drift = np.array([0.5, 0.2, 1.0]) + np.outer(t, [0.9, 0.0, 0.3])
    tracks = [still, drift]
    for length, gap_at in ((0.2, None), (0.205, None), (0.3, 40), (0.3, 62), (0.5, 100)):
        track = still.copy()
        k = np.flatnonzero((t >= 1.0) & (t < 1.0 + length + 1e-9))
        s = t[k] - t[k[0]]
        track[k] = np.column_stack([2.0 - 4.0 * s, 0.1 + 0.5 * s, 1.0 + 3.0 * s - 4.905 * s**2])
        track[k] += rng.normal(0, 2e-3, (len(k), 3))
        if gap_at is not None:
            track[k[0] + gap_at : k[0] + gap_at + 16] = np.nan  # a gap of 16 frames
        tracks.append(track)
    # Where ten samples already last 0.2 s: an occlusion after 40 samples, a marker seen
    # every 8th frame.
    long_gap = tracks[-1].copy()
    k = np.flatnonzero(t >= 1.0)[0]
    long_gap[k + 40 : k + 95] = np.nan
    sparse = tracks[-1].copy()
    sparse[np.arange(900) % 8 != 0] = np.nan
    tracks += [long_gap, sparse]
    rec = SimpleNamespace(t_s=t, name="r")
    slow = SimpleNamespace(t_s=np.arange(30) / 30.0, name="r30")  # a 30 Hz recording
    s = slow.t_s[3:24] - slow.t_s[3]
    at_30 = np.full((30, 3), np.nan)
    at_30[3:24] = np.column_stack([2.0 - 4.0 * s, 0.1 + 0.5 * s, 1.0 + 3.0 * s - 4.905 * s**2])
    cases = [(rec, x, {}) for x in tracks] + [
        (slow, at_30, {}),
        (rec, tracks[2], {"min_duration_s": 0.02}),
    ]

    def cuts(rec, track, options):
        return [(len(f.t_s), f.p_world[0].tolist()) for f in cut_flights(rec, track, **options)]

    pruned = [cuts(*case) for case in cases]
    monkeypatch.setattr(mocap, "_hopeless", lambda t, p, *rest: np.zeros(len(t), dtype=bool))
    unpruned = [cuts(*case) for case in cases]
    assert pruned == unpruned
    assert sum(map(len, pruned)) >= 7 and pruned[0] == pruned[1] == []
    assert all(pruned[-4:])  # each border case found its flight
    for (rec, track, options), flights in zip(cases, pruned, strict=True):
        cut = _cut_one_fit_at_a_time(rec, track, **options)
        assert flights == [(b - a + 1, track[a].tolist()) for a, b in cut]
