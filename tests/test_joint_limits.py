"""Joint limits as a hard constraint: references never leave them, the arm brakes in time,
a lost ball is given up after a stated time, a catch beyond the limits is declined."""

import numpy as np
import pytest

from catchmap.arm.robot import Q_READY, Robot
from catchmap.ball.flight import acceleration
from catchmap.ball.scenarios import generate_throws
from catchmap.control.direct import CatchController, ControllerConfig
from catchmap.control.limits import (
    ARM_MARGIN_RAD,
    LIMIT_MARGIN_RAD,
    LimitShield,
    braking_deceleration,
    coupled_deceleration,
)
from catchmap.control.servo import Reference
from catchmap.control.types import BallState, JointState
from catchmap.mapping.learned import load_default_mapping

ROBOT = Robot()
DECEL = braking_deceleration(ROBOT, 0.8)


def _ramp_into_the_upper_limit(shield, joint, speed, steps):
    """A reference moving at ``speed`` through J``joint``'s upper limit and back."""
    shaped = []
    q = Q_READY.copy()
    for k in range(steps):
        t = k * 1e-3
        q_raw = Q_READY.copy()
        q_raw[joint] = ROBOT.q_max[joint] - 0.6 + speed * t - 0.5 * 4.0 * speed * t**2
        qd_raw = np.zeros(4)
        qd_raw[joint] = speed - 4.0 * speed * t
        ref, _ = shield.shape(Reference(q_raw, qd_raw, np.zeros(4)))
        shaped.append((q_raw.copy(), ref))
        q = ref.q
    return shaped, q


def test_the_shield_passes_a_safe_reference_unchanged():
    shield = LimitShield(ROBOT, DECEL, 1e-3)
    ref = Reference(Q_READY.copy(), np.array([0.1, -0.1, 0.0, 0.2]), np.ones(4))
    out, shaped = shield.shape(ref)
    assert out is ref and not shaped


def test_a_reference_into_a_limit_stops_before_it_and_rejoins_when_it_comes_back():
    shield = LimitShield(ROBOT, DECEL, 1e-3)
    joint = 3
    shaped, _ = _ramp_into_the_upper_limit(shield, joint, speed=5.0, steps=500)
    raw_peak = max(raw[joint] for raw, _ in shaped)
    assert raw_peak > ROBOT.q_max[joint], "the test must drive the raw reference over"
    q = np.array([ref.q[joint] for _, ref in shaped])
    qd = np.array([ref.qd[joint] for _, ref in shaped])
    assert q.max() <= ROBOT.q_max[joint] - LIMIT_MARGIN_RAD + 1e-12
    # Held back, it brakes no harder than the shield's deceleration: it saw the limit in
    # time (position-aware), and rests at the margin until the raw reference returns.
    held = np.array([ref.q[joint] != raw[joint] for raw, ref in shaped])
    assert held.sum() > 10
    assert np.max(np.abs(np.diff(qd)[held[1:]])) <= DECEL[joint] * 1e-3 + 1e-9
    assert qd[np.argmax(q)] == 0.0
    # At the end the raw reference is back inside, heading away: the shield follows it.
    last_raw, last_ref = shaped[-1]
    np.testing.assert_allclose(last_ref.q, last_raw)
    assert not shield.engaged.any()


def test_reference_speeds_are_clipped_to_the_limits():
    shield = LimitShield(ROBOT, DECEL, 1e-3)
    ref, shaped = shield.shape(Reference(Q_READY.copy(), 2.0 * ROBOT.qd_max, np.zeros(4)))
    assert shaped and np.all(np.abs(ref.qd) <= ROBOT.qd_max)


def test_a_reference_starting_beyond_a_limit_is_brought_inside():
    shield = LimitShield(ROBOT, DECEL, 1e-3)
    q = ROBOT.q_max + 0.5
    ref, shaped = shield.shape(Reference(q, np.full(4, 3.0), np.zeros(4)))
    assert shaped and np.all(ref.q <= ROBOT.q_max) and np.all(ref.q >= ROBOT.q_min)


def test_the_coupled_deceleration_is_there_with_every_joint_braking_in_every_pose():
    coupled = coupled_deceleration(ROBOT, 0.8)
    assert np.all(coupled > 0.0) and np.all(coupled < DECEL)
    rng = np.random.default_rng(3)
    for _ in range(300):
        q = rng.uniform(ROBOT.q_min, ROBOT.q_max)
        need = np.abs(ROBOT.mass_matrix(q)) @ coupled + np.abs(ROBOT.gravity(q))
        # The grid is 5 poses per joint: off it, allow what the grid cannot see.
        assert np.all(need <= 0.8 * ROBOT.tau_max * 1.05), (q, need / ROBOT.tau_max)


def test_an_arm_running_ahead_of_its_reference_into_a_limit_is_stopped_from_where_it_is():
    coupled = coupled_deceleration(ROBOT, 0.8)
    shield = LimitShield(ROBOT, DECEL, 1e-3, arm_decel=coupled)
    joint = 1
    # The reference is at rest well inside; the arm itself is 0.3 rad short of J2's upper
    # limit at 12 rad/s, more than it can stop from even at the deceleration it has alone.
    q_ref = Q_READY.copy()
    q_arm, qd_arm = Q_READY.copy(), np.zeros(4)
    q_arm[joint], qd_arm[joint] = ROBOT.q_max[joint] - 0.3, 12.0
    assert 12.0**2 / (2 * DECEL[joint]) > 0.3 - ARM_MARGIN_RAD
    here = shield.stop_deceleration(q_arm, qd_arm)
    assert np.all(here >= coupled - 1e-9) and np.all(here <= DECEL + 1e-9)
    ref, shaped = shield.shape(Reference(q_ref, np.zeros(4), np.zeros(4)), q_arm, qd_arm)
    assert shaped and shield.stopping and shield.stopped_for == joint
    assert shield.engaged.all(), "every joint stops"
    # It brakes from the arm's state (not from the reference 0.3 rad behind), at a speed
    # from which the stop's deceleration brings it to rest inside the limits.
    assert ref.q[joint] == pytest.approx(q_arm[joint], abs=0.02)
    room = ROBOT.q_max[joint] - LIMIT_MARGIN_RAD - ref.q[joint]
    assert 0.0 <= ref.qd[joint] <= np.sqrt(2 * here[joint] * room) + 1e-9
    assert ref.q[joint] <= ROBOT.q_max[joint] - LIMIT_MARGIN_RAD
    # The same arm at rest there, or slow enough to stop, is left alone.
    for speed in (0.0, 1.0):
        shield.reset()
        qd_arm[joint] = speed
        ref, shaped = shield.shape(Reference(q_ref, np.zeros(4), np.zeros(4)), q_arm, qd_arm)
        assert not shaped and not shield.stopping


def _stop_deceleration_on_arrays(shield, q, qd, joints=None):
    """LimitShield.stop_deceleration's formula on arrays (as its docstring states it)."""
    push = ROBOT.mass_matrix(q) @ (np.sign(qd) * shield.decel)
    h = ROBOT.inverse_dynamics(q, qd, np.zeros_like(q))
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(push > 0, (shield._budget + h) / push, (shield._budget - h) / -push)
    bound = np.where(np.abs(push) > 1e-9, bound, np.inf)
    if joints is not None:
        bound = np.where(joints, bound, np.inf)
    return min(max(float(np.min(bound)), shield._floor), 1.0) * shield.decel


def test_the_shields_closer_look_on_floats_is_its_array_formula():
    """The arm's closer look runs on floats: the same deceleration bit for bit as the array
    formula (NaN's bits included), and the same joints at risk as LimitShield.safe, over
    poses in and beyond the limits, fast, with NaN and inf."""
    from catchmap.control.limits import _unsafe

    shield = LimitShield(ROBOT, DECEL, 1e-3, arm_decel=coupled_deceleration(ROBOT, 0.8))
    rng = np.random.default_rng(12)
    for k in range(4000):
        q = rng.uniform(ROBOT.q_min - 0.2, ROBOT.q_max + 0.2)
        qd = rng.normal(scale=[0.3, 3.0, 10.0][k % 3], size=4)
        if k % 13 == 0:
            (q, qd)[k % 2][k % 4] = [np.nan, np.inf, -np.inf, 0.0][k // 13 % 4]
        joints = None if k % 3 == 0 else rng.uniform(size=4) < 0.6
        expected = _stop_deceleration_on_arrays(shield, q, qd, joints)
        assert shield.stop_deceleration(q, qd, joints).tobytes() == expected.tobytes(), k
        decel, low, high = (x.tolist() for x in (expected, shield.arm_low, shield.arm_high))
        at_risk = _unsafe(q.tolist(), qd.tolist(), decel, low, high)
        assert at_risk == (~shield.safe(q, qd, expected, shield.arm_low, shield.arm_high)).tolist()


def _run(controller, ball_at, steps, joints=None):
    controller.reset()
    commands = []
    for k in range(steps):
        state = joints(k) if joints else JointState(Q_READY.copy(), np.zeros(4))
        commands.append(controller.step(k * 1e-3, ball_at(k), state))
    return commands


@pytest.fixture(scope="module")
def controller():
    return CatchController(ROBOT, load_default_mapping(ROBOT))


@pytest.fixture(scope="module")
def throw():
    return generate_throws(1, seed=0)[0]


def _ball(throw, k):
    v = throw.v_release
    return BallState(throw.t_s[k], throw.p_world[k], v, acceleration(v))


def test_a_ball_lost_while_tracking_is_given_up_after_the_stated_time(controller, throw):
    lost_at = 40
    commands = _run(controller, lambda k: _ball(throw, k) if k < lost_at else None, 120)
    timeout_steps = round(ControllerConfig().lost_ball_s / 1e-3)
    # The last ball is seen on cycle lost_at - 1; the stale reference is kept meanwhile.
    assert commands[lost_at + timeout_steps - 2].phase == "track"
    given_up = commands[lost_at + timeout_steps + 1]
    assert given_up.phase in ("brake", "hold") and "ball lost" in given_up.failure


def test_a_ball_seen_too_late_is_declined(controller, throw):
    # The ball first seen 60 ms before it reaches the catching surface: the start
    # correction would ask many times the torque limits.
    first = len(throw.t_s) - 1
    while first > 0 and ROBOT.catch_position(Q_READY)[0] < throw.p_world[first][0] - 0.6:
        first -= 1
    commands = _run(controller, lambda k: _ball(throw, min(first + k, len(throw.t_s) - 1)), 30)
    declined = [c for c in commands if c.failure]
    assert declined and declined[0].failure.startswith("declined"), commands[-1].failure
    assert all(np.all(np.abs(c.tau) <= ROBOT.tau_max) for c in commands)


def test_balls_behind_and_past_the_base_leave_the_arm_within_its_limits():
    # Off-nominal balls (the ``stray`` family), simulated in MuJoCo: one thrown from behind
    # the arm, where the mapping turns J1 past its limit (without the limit shield the arm
    # ends 0.2 rad beyond it), one behind the base and one at the pedestal.
    from catchmap.evaluation.episode import build_rig, run_throw

    rig = build_rig()
    throws = generate_throws(6, seed=1, scenario="stray")
    for throw in (throws[5], throws[1], throws[4]):
        record = run_throw(throw, rig=rig)
        assert record.sim_steps > 0
        assert record.joint_limit_margin_rad >= 0.0, (throw.name, record)


def test_the_campaign_throws_that_ended_beyond_a_limit_now_stay_inside():
    # The three worst of the 10,000-throw campaign (seed 11) before the shield checked the
    # measured arm: J3 0.084 and 0.070 rad and J1 0.045 rad beyond their limits, carried
    # there by the coupling of other joints braking.
    from catchmap.ball.scenarios import stray_throws
    from catchmap.evaluation.episode import build_rig, run_throw

    rig = build_rig()
    throws = stray_throws(1226, seed=11)
    for k in (174, 906, 1225):
        record = run_throw(throws[k], rig=rig)
        assert record.joint_limit_margin_rad >= 0.0, (throws[k].name, record)


def test_the_summary_shows_the_smallest_margin_and_flags_a_throw_beyond_a_limit():
    from dataclasses import replace

    from catchmap.evaluation.record import ThrowRecord
    from catchmap.evaluation.stats import summarize

    base = ThrowRecord.failed("a", 4, "x")
    inside = [replace(base, name=f"t{k}", joint_limit_margin_rad=0.1 * (k + 1)) for k in range(3)]
    summary = summarize(inside, 1.0)
    assert summary.joint_limit_margin_rad == pytest.approx(0.1)
    assert summary.joint_limit_violations == 0 and "no limit crossed" in summary.table()
    beyond = summarize([*inside, replace(base, name="t9", joint_limit_margin_rad=-0.02)], 1.0)
    assert beyond.joint_limit_violations == 1 and "VIOLATED" in beyond.table()
