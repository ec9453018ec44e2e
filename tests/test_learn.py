"""Learning α* (eq. 11), mapping files, the shipped mappings, and their commands."""

import json

import numpy as np
import pytest

from catchmap.__main__ import main
from catchmap.arm.robot import Robot
from catchmap.ball.flight import flight_states
from catchmap.ball.scenarios import generate_throws
from catchmap.errors import MappingFileError
from catchmap.learning.learn import LearnConfig, learn_mapping
from catchmap.learning.problem import prepare
from catchmap.learning.report import report_throw
from catchmap.mapping.fast import FastTrace
from catchmap.mapping.learned import (
    LearnedMapping,
    load_default_mapping,
    load_mapping,
    save_mapping,
)
from catchmap.mapping.mapping import Mapping
from catchmap.mapping.trace import trace_throw


@pytest.fixture(scope="module")
def small():
    config = LearnConfig(n_train=8, seed=3, n_heldout=6, heldout_seed=4, max_iter=60)
    return learn_mapping(config)


def test_learning_brings_training_throws_within_limits(small):
    learned, summary = small
    train = summary["train"]
    assert train["within_limits_fraction_unoptimized"] < 1.0, "α = 0 breaks a limit"
    assert train["within_limits_fraction"] == 1.0
    assert train["cost_ratio"] < 1.0
    assert summary["solver"]["slack"] < 1e-6
    assert learned.alpha.shape == (learned.spec.n_basis, 4)
    for key in ("within_limits_fraction", "cost_ratio"):
        assert key in summary["heldout"]
    assert summary["seconds"] > 0


def test_learned_alpha_is_what_the_reports_say(small):
    """Re-evaluate a training throw independently and find the limits held."""
    learned, _ = small
    robot = Robot()
    mapping = Mapping(robot, learned.spec)
    throw = generate_throws(8, seed=3)[5]
    data = prepare(mapping, trace_throw(mapping, flight_states(throw)))
    report = report_throw(robot, data, learned.alpha)
    assert report.within_limits
    assert np.all(report.peak_tau <= 1.0) and np.all(report.peak_qd <= 1.0)


def test_mapping_file_round_trip_and_refusals(small, tmp_path):
    learned, _ = small
    path = tmp_path / "m.json"
    save_mapping(path, learned)
    back = load_mapping(path, Robot())
    np.testing.assert_array_equal(back.alpha, learned.alpha)
    assert back.spec == learned.spec
    with pytest.raises(MappingFileError, match="profile 'highspeed', not 'stock'"):
        load_mapping(path, Robot("stock"))
    doc = json.loads(path.read_text())
    doc["urdf_sha256"] = "0" * 64
    other = tmp_path / "other_arm.json"
    other.write_text(json.dumps(doc))
    with pytest.raises(MappingFileError, match="learned for another arm"):
        load_mapping(other, Robot())
    doc["version"] = 99
    other.write_text(json.dumps(doc))
    with pytest.raises(MappingFileError, match="version 99"):
        load_mapping(other)
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(MappingFileError, match="not a readable mapping file"):
        load_mapping(tmp_path / "bad.json")
    with pytest.raises(MappingFileError, match="no such mapping file"):
        load_mapping(tmp_path / "missing.json")


def test_wrong_alpha_shape_is_refused(small, tmp_path):
    learned, _ = small
    broken = LearnedMapping(learned.spec, learned.alpha[:3], learned.profile, learned.urdf_sha256)
    save_mapping(tmp_path / "m.json", broken)
    with pytest.raises(MappingFileError, match="alpha must be"):
        load_mapping(tmp_path / "m.json")


def test_shipped_highspeed_mapping_keeps_new_throws_within_limits():
    robot = Robot()
    learned = load_default_mapping(robot)
    mapping = Mapping(robot, learned.spec)
    fast = FastTrace(mapping)
    throws = generate_throws(40, seed=777, robot=robot)
    reports = [
        report_throw(
            robot,
            prepare(mapping, trace_throw(mapping, flight_states(t), fast=fast)),
            learned.alpha,
        )
        for t in throws
    ]
    assert np.mean([r.within_limits for r in reports]) >= 0.9


def test_shipped_mappings_exist_for_every_profile():
    for profile in ("highspeed", "stock"):
        learned = load_default_mapping(Robot(profile))
        assert learned.meta["summary"]["train"]["n"] >= 50


def test_learn_and_figure2_commands(tmp_path, capsys):
    out, summary = tmp_path / "m.json", tmp_path / "s.json"
    code = main(["learn", "--n", "5", "--heldout", "3", "--out", str(out), "--json", str(summary)])
    assert code == 0
    doc = json.loads(summary.read_text())
    for key in ("within_limits_fraction", "cost_ratio"):
        assert key in doc["heldout"]
    assert "within_limits_fraction" in doc["train"] and doc["seconds"] > 0
    assert "catch feasible" in capsys.readouterr().out
    assert main(["figure2", "--out", str(tmp_path / "fig"), "--mapping", str(out)]) == 0
    assert (tmp_path / "fig" / "figure2.png").stat().st_size > 10_000
    rows = (tmp_path / "fig" / "figure2.csv").read_text().splitlines()
    assert rows[0].startswith("t_s,q4_opt_rad") and len(rows) > 100


def test_learn_refuses_bad_input_in_one_line(tmp_path, capsys):
    assert (
        main(["learn", "--throws", str(tmp_path / "nowhere"), "--out", str(tmp_path / "m.json")])
        == 1
    )
    err = capsys.readouterr().err.strip()
    assert "does not exist" in err and "\n" not in err
    assert not (tmp_path / "m.json").exists()
    assert (
        main(["figure2", "--mapping", str(tmp_path / "none.json"), "--out", str(tmp_path / "f")])
        == 1
    )
    assert "no such mapping file" in capsys.readouterr().err
