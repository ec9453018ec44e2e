"""Learning α* (eq. 11), mapping files, the shipped mappings, and their commands."""

import json

import numpy as np
import pinocchio as pin
import pytest

from catchmap.__main__ import main
from catchmap.arm.robot import Robot
from catchmap.ball.flight import flight_states
from catchmap.ball.scenarios import generate_throws
from catchmap.errors import InvalidParameter, MappingFileError
from catchmap.learning.dynamics import BatchDynamics
from catchmap.learning.learn import LearnConfig, _flights, learn_mapping
from catchmap.learning.problem import build_problem, fit_scaling, prepare
from catchmap.learning.report import report_throw
from catchmap.mapping.fast import FastTrace
from catchmap.mapping.learned import (
    LearnedMapping,
    load_default_mapping,
    load_mapping,
    save_mapping,
)
from catchmap.mapping.mapping import Mapping
from catchmap.mapping.spec import MappingSpec
from catchmap.mapping.trace import trace_throw
from hostile import changed, one_line_refusal, run_in_process, snapshot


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
    assert summary["solver"]["converged"] is True
    assert summary["solver"]["iterations"] < 60
    assert summary["notes"] == []
    assert learned.alpha.shape == (learned.spec.n_basis, 4)
    for key in ("within_limits_fraction", "cost_ratio"):
        assert key in summary["heldout"]
    assert summary["seconds"] > 0


@pytest.fixture(scope="module")
def problem():
    """Eq. 11 over five paper throws, scaled as learning scales it."""
    robot = Robot()
    mapping = Mapping(robot, MappingSpec())
    throws = generate_throws(5, seed=11, robot=robot)
    traces = [trace_throw(mapping, flight_states(t), t.name) for t in throws]
    mapping = Mapping(robot, fit_scaling(mapping.spec, traces))
    return build_problem(mapping, [prepare(mapping, t) for t in traces], stride=8)


def test_batch_dynamics_is_pinocchio():
    robot = Robot()
    rng = np.random.default_rng(5)
    q, qd, qdd = (rng.uniform(-2.0, 2.0, (7, 4)) for _ in range(3))
    for dynamics in (BatchDynamics(robot), BatchDynamics(robot, use_compiler=False)):
        tau, jac = dynamics(q, qd, qdd)
        for k in range(7):
            d_q, d_qd, M = pin.computeRNEADerivatives(robot.model, robot.data, q[k], qd[k], qdd[k])
            np.testing.assert_allclose(tau[k], robot.inverse_dynamics(q[k], qd[k], qdd[k]))
            np.testing.assert_allclose(jac[k, :, 0], d_q, atol=1e-10)
            np.testing.assert_allclose(jac[k, :, 1], d_qd, atol=1e-10)
            np.testing.assert_allclose(jac[k, :, 2], np.triu(M) + np.triu(M, 1).T, atol=1e-10)


def test_problem_derivatives_match_finite_differences(problem):
    rng = np.random.default_rng(2)
    a = 0.3 * rng.standard_normal(problem.n_alpha)
    d = rng.standard_normal(problem.n_alpha)
    h = 1e-6
    ev, plus, minus = (problem.evaluate(a + e * h * d) for e in (0.0, 1.0, -1.0))
    fd = (plus.values - minus.values) / (2 * h)
    np.testing.assert_allclose(problem.linearize(ev, d) - ev.values, fd, atol=1e-6)
    n, kinds, m = ev.values.shape
    s, k, j = (i.ravel() for i in np.indices((n, kinds, m)))
    np.testing.assert_allclose(problem.jacobian_rows(ev, s, k, j) @ d, fd[s, k, j], atol=1e-6)
    assert ev.grad @ d == pytest.approx((plus.cost - minus.cost) / (2 * h), rel=1e-6)
    # The speed terms are affine in a: their Gauss-Newton Hessian is exact, so the model's
    # curvature along d matches the cost's within what the torque terms' curvature adds.
    curvature = (plus.cost - 2 * ev.cost + minus.cost) / h**2
    assert d @ ev.gauss_newton @ d == pytest.approx(curvature, rel=0.1)


def test_learned_alpha_is_a_local_minimum(small):
    """No small move of α* lowers the objective: the solver stopped at an optimum."""
    learned, _ = small
    robot = Robot()
    mapping = Mapping(robot, learned.spec)
    throws = generate_throws(8, seed=3, robot=robot)
    datas = [prepare(mapping, trace_throw(mapping, flight_states(t))) for t in throws]
    problem = build_problem(mapping, datas, stride=4)
    a = learned.alpha.T.ravel()
    best = problem.evaluate(a).merit
    rng = np.random.default_rng(8)
    for _ in range(20):
        step = 1e-3 * rng.standard_normal(problem.n_alpha)
        assert problem.evaluate(a + step).merit >= best - 1e-9


def test_flights_flown_together_are_flights_flown_alone():
    throws = generate_throws(6, seed=21, robot=Robot(), scenario="gust") + generate_throws(
        4, seed=22, robot=Robot(), scenario="deflect"
    )
    for throw, together in zip(throws, _flights(throws), strict=True):
        alone = flight_states(throw)
        for key in ("t_s", "p", "v", "a"):
            np.testing.assert_array_equal(getattr(together, key), getattr(alone, key))


def test_stock_arm_learns_and_says_it_cannot_catch():
    """No α lowers the joint speed at the catch: the stock arm's result is 0% within the
    limits, learned and reported, not an exception."""
    learned, summary = learn_mapping(LearnConfig(profile="stock", n_train=5, seed=3, n_heldout=0))
    train = summary["train"]
    assert learned.profile == "stock" and train["n"] == 5 and train["excluded"] == []
    assert train["within_limits_fraction"] == 0.0 and train["catch_feasible_fraction"] == 0.0
    assert any("cannot be caught" in note for note in summary["notes"])
    assert summary["solver"]["slack"] > 1.0
    assert isinstance(summary["solver"]["converged"], bool)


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


def test_the_mapping_says_what_ball_speeds_it_was_learned_over(small):
    """The range of the ball's speed at the motion start over the throws learned from:
    the controller uses α* within it (ControllerConfig.learned_speed_margin)."""
    learned, summary = small
    assert not summary["train"]["excluded"]
    speeds = [float(np.linalg.norm(s.v[0])) for s in _flights(generate_throws(8, seed=3))]
    assert learned.start_speeds == (round(min(speeds), 4), round(max(speeds), 4))


def test_mapping_file_round_trip_and_refusals(small, tmp_path):
    learned, _ = small
    path = tmp_path / "m.json"
    save_mapping(path, learned)
    back = load_mapping(path, Robot())
    np.testing.assert_array_equal(back.alpha, learned.alpha)
    assert back.spec == learned.spec and back.start_speeds == learned.start_speeds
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
    with pytest.raises(MappingFileError, match=r"bad\.json: not readable JSON \(Expecting"):
        load_mapping(tmp_path / "bad.json")
    with pytest.raises(MappingFileError, match=r"missing\.json: no such file; check the path"):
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
    assert isinstance(doc["solver"]["converged"], bool) and doc["solver"]["iterations"] > 0
    printed = capsys.readouterr().out
    assert "catch feasible" in printed and "converged" in printed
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
    assert "none.json: no such file" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("field", "value", "pattern"),
    [
        ("degree", 99, r"degree \(--degree\) must be an integer in \[2, 12\], got 99 "),
        ("degree", 4.0, r"degree \(--degree\) must be an integer .*got 4.0 \(a number\)"),
        ("n_train", 10**12, r"n_train \(--n\) must be an integer in \[3, 1000\]"),
        ("n_heldout", 10**6, r"n_heldout \(--heldout\) must be an integer in \[0, 2000\]"),
        ("seed", -1, r"seed \(--seed\) must be an integer in \[0, 9223372036854775807\]"),
        ("stride", 0, r"stride must be an integer in \[1, 100\]"),
        ("margin", float("nan"), r"margin must be a finite number in \[0.01, 1\], got NaN"),
        ("profile", "fast", r"profile \(--profile\) must be one of highspeed, stock"),
    ],
)
def test_learn_config_refuses_what_it_cannot_learn_before_any_work(field, value, pattern):
    """C9: `learn --degree 99` allocated 195 GiB after 39 s; mapping files cap N at 12."""
    with pytest.raises(InvalidParameter, match=pattern) as info:
        LearnConfig(**{field: value})
    assert "\n" not in str(info.value)


def test_learn_command_refuses_a_degree_beyond_mapping_files_in_one_line(tmp_path, capsys):
    with pytest.raises(InvalidParameter, match=r"degree N must be in \[2, 12\], got 13"):
        MappingSpec(degree=13)
    before = snapshot(tmp_path)
    argv = ["learn", "--degree", "99", "--out", str(tmp_path / "m.json")]
    status, _, err = run_in_process(argv, capsys)
    assert status == 1
    assert one_line_refusal(err, "learn").endswith(
        "degree (--degree) must be an integer in [2, 12], got 99 (an integer); mapping files "
        "cap it (the paper's N is 4)"
    )
    assert changed(before, snapshot(tmp_path)) == []
