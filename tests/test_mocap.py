"""Real recorded throws: the Qualisys reader, flight cutting, placement, prediction."""

import os
from pathlib import Path

import numpy as np
import pytest

from catchmap.__main__ import main
from catchmap.arm.robot import Robot
from catchmap.ball.flight import flight_states
from catchmap.ball.mocap import (
    flights_in,
    flights_of,
    place_toward,
    prediction_errors,
    read_qualisys_tsv,
)
from catchmap.ball.throw_file import read_throws, write_throw
from catchmap.errors import ThrowFileError
from catchmap.mapping.mapping import Mapping
from catchmap.mapping.trace import trace_throw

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
            r"FREQUENCY '300 Hz' is not a number; write the frame rate in \[Hz\] alone",
        ),
        (_with_header("FREQUENCY", "0"), r"FREQUENCY 0 is not a frame rate; it must be in"),
        (_with_header("FREQUENCY", "nan"), r"FREQUENCY nan is not a frame rate"),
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
    assert main(["mocap", str(DATA), "--out", str(out)]) == 0
    first = {p.relative_to(out): p.read_bytes() for p in out.rglob("*.csv")}
    (stale,) = read_throws(out / "raw")
    write_throw(out / "raw" / "old-flight07.csv", stale)  # an earlier run's extra flight
    assert main(["mocap", str(DATA), "--out", str(out)]) == 0
    assert {p.relative_to(out): p.read_bytes() for p in out.rglob("*.csv")} == first
    assert not list(tmp_path.rglob(".*")), "no temporary folder left"
    (out / "placed" / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert main(["mocap", str(DATA), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "holds notes.txt, which catchmap did not write" in err and "\n" not in err.strip()
    assert (out / "placed" / "notes.txt").read_text() == "mine"
    assert len(list((out / "raw").iterdir())) == 1
