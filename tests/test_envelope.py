"""The catchability envelope: a physical bound from the true flight, not the controller."""

from dataclasses import replace

import numpy as np
import pytest

from catchmap.arm.robot import Q_READY
from catchmap.ball.scenarios import SCENARIOS, generate_throws, stray_throws
from catchmap.evaluation.envelope import best_accelerations, catchability, reach_time
from catchmap.evaluation.episode import build_rig


@pytest.fixture(scope="module")
def rig():
    return build_rig(vision="ideal")


def test_paper_throws_are_catchable_with_time_to_spare(rig):
    for throw in generate_throws(4, seed=21):
        verdict = catchability(rig.mapping, throw, Q_READY)
        assert verdict.catchable and verdict.why == ""
        assert 0 < verdict.reach_s < verdict.time_left_s


def test_the_same_flight_seen_later_is_no_longer_catchable(rig):
    """Flight k first seen 2.5 m from the shoulder, then the same flight first seen 0.9 m
    away: the time left shrinks by the flight between, the reach stays the same."""
    far, near = (
        generate_throws(1, seed=5, scenario=replace(SCENARIOS["late"], visible_within_m=(d, d)))[0]
        for d in (2.5, 0.9)
    )
    early, late = catchability(rig.mapping, far, Q_READY), catchability(rig.mapping, near, Q_READY)
    assert early.catchable and not late.catchable
    assert late.why.startswith("reach takes") and late.reach_s == pytest.approx(early.reach_s)
    assert early.time_left_s - late.time_left_s == pytest.approx(near.t_s[0] - far.t_s[0])
    assert late.by_impact is not None  # asked where the matched catch is not open


def test_a_ball_that_never_reaches_the_surface_is_not_catchable(rig):
    wide = next(t for t in stray_throws(12, seed=3) if "wide" in t.name)
    verdict = catchability(rig.mapping, wide, Q_READY)
    assert not verdict.catchable and verdict.why == "never crosses the catching surface"
    assert np.isnan(verdict.time_left_s)


def test_the_reach_bound_is_time_optimal_and_optimistic(rig):
    robot = rig.robot
    assert reach_time(robot, Q_READY, Q_READY, np.zeros(4)) == pytest.approx(0.0, abs=1e-6)
    # One joint alone, 1 rad at rest to rest: no faster than its speed limit and its best
    # acceleration allow (cruise, or a triangle profile).
    a, v = best_accelerations(robot)[1], robot.qd_max[1]
    target = Q_READY + np.array([0.0, 1.0, 0.0, 0.0])
    bound = 1.0 / v + v / a if 1.0 > v**2 / a else 2 * np.sqrt(1.0 / a)
    assert reach_time(robot, Q_READY, target, np.zeros(4)) >= bound - 1e-3
    # Each joint's best acceleration is at least what it has at the ready pose.
    ready = robot.tau_max / np.diag(robot.mass_matrix(Q_READY))
    assert np.all(np.array(best_accelerations(robot)) >= ready - 1e-9)


def test_records_carry_the_envelope_whatever_the_controller(rig):
    from catchmap.evaluation.compare import compare_controllers

    throws = generate_throws(2, seed=8, scenario="late")
    comparison = compare_controllers(throws, ["direct", "direct0"], vision="ideal")
    a, b = comparison.records["direct"], comparison.records["direct0"]
    assert [r.catchable for r in a] == [r.catchable for r in b]
    assert all(r.catchable is not None and np.isfinite(r.time_left_s) for r in a)
    summary = comparison.summaries["direct"].catchable
    assert summary["n"] == sum(r.catchable for r in a)
