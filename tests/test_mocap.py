"""Real recorded throws: the Qualisys reader, flight cutting, placement, prediction."""

from pathlib import Path

import numpy as np
import pytest

from catchmap.__main__ import main
from catchmap.arm.robot import Robot
from catchmap.ball.flight import flight_states
from catchmap.ball.mocap import flights_in, place_toward, prediction_errors, read_qualisys_tsv
from catchmap.ball.throw_file import read_throws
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
