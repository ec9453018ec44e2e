"""The free-intercept rival (``intercept``, ``intercept-oracle``): its closed-form inverse
kinematics, its flight prediction against the simulation's own, an intercept on the flight
and inside the limits, a plan within the torque limits, a re-plan that follows a
deflection and one that waits for a late ball, the direct controller's hand, an oracle that
fails closed without its truth, and the same copy and safety properties as the others."""

import copy
import dataclasses
import math
import pickle

import numpy as np
import pytest

from catchmap.arm.robot import Q_READY, Robot
from catchmap.ball.flight import FlightPredictor, flight_states, fly
from catchmap.ball.params import DEFAULT_BALL
from catchmap.ball.scenarios import generate_throws
from catchmap.ball.throw import Deflection, Throw
from catchmap.control.intercept import (
    CAGE_M,
    HORIZON_S,
    PLAN_TORQUE_SHARE,
    PREDICT_STEP_S,
    InterceptController,
    InterceptOracle,
)
from catchmap.control.registry import CONTROLLERS, make_controller
from catchmap.control.types import BallState, JointState
from catchmap.errors import InvalidParameter
from catchmap.mapping.learned import load_default_mapping

ROBOT = Robot()
LEARNED = load_default_mapping(ROBOT)
THROWS = generate_throws(3, seed=0, scenario="paper")
HAND = (
    "close_lead_s",
    "on_palm_m",
    "finger_speed",
    "fingers_open",
    "fingers_closed",
    "follow_decel",
    "follow_jerk",
    "brake_torque_fraction",
)


def _ball(states, k) -> BallState:
    return BallState(states.t_s[k], states.p[k], states.v[k], states.a[k])


def _feed(controller, states, steps, start=0, reset=True):
    """Step ``controller`` on a flight's ideal ball states from sample ``start``, the arm
    from its ready pose and then exactly on its reference; returns (command, plan) per
    cycle."""
    if reset:
        controller.reset()
    q, qd = Q_READY.copy(), np.zeros(ROBOT.nq)
    out = []
    for k in range(start, min(start + steps, len(states.t_s))):
        command = controller.step(states.t_s[k], _ball(states, k), JointState(q, qd))
        out.append((command, controller._trajectory))
        q, qd = command.q_des, command.qd_des
    return out


def _predicted(states, t_plan):
    """The nominal ball's flight predicted from the ideal state at ``t_plan`` [s], as the
    intercept sees it: (times [s], states (p, v, a) per row)."""
    k = int(np.argmin(np.abs(states.t_s - t_plan)))
    predictor = FlightPredictor(DEFAULT_BALL, round(HORIZON_S / PREDICT_STEP_S), PREDICT_STEP_S)
    rows = predictor.predict(states.p[k], states.v[k]).copy()
    return states.t_s[k] + PREDICT_STEP_S * np.arange(len(rows)), rows


def _on_prediction(states, t_plan, t, p):
    """The predicted flight's position at ``t`` [s] (a sample of its grid) and how far ``p``
    [m] is from it."""
    times, rows = _predicted(states, t_plan)
    j = int(np.argmin(np.abs(times - t)))
    assert abs(times[j] - t) < 1e-9, "the intercept's time is a sample of the prediction"
    return rows[j, :3], float(np.linalg.norm(rows[j, :3] - p))


def test_elbow_reach_is_the_arms_inverse_kinematics():
    controller = InterceptController(ROBOT, LEARNED)
    reach = controller.reach
    rng = np.random.default_rng(7)
    n = 200
    q = np.zeros((n, ROBOT.nq))
    q[:, 0] = rng.uniform(-2.0, 2.0, n)
    q[:, 1] = rng.uniform(-1.5, 1.5, n)
    q[:, 3] = rng.uniform(reach.peak + 0.05, 3.0, n)  # J3 stays 0, the nominal
    points = np.array([ROBOT.catch_position(x) for x in q])
    q_map, normal, ok = reach.solve(points)
    assert ok.all()
    for k in range(n):
        solved = np.zeros(ROBOT.nq)
        solved[reach.mapped] = q_map[k]
        np.testing.assert_allclose(ROBOT.catch_position(solved), points[k], atol=1e-9)
        np.testing.assert_allclose(ROBOT.catch_pose(solved)[1][:, 2], normal[k], atol=1e-9)
        # The elbow's side is the one of the pose the point came from.
        assert solved[3] == pytest.approx(q[k, 3], abs=1e-6)
    # Beyond the longest reach, in any direction: not reachable.
    d = rng.normal(size=(100, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    far = reach.near.o + d * reach.r_max * rng.uniform(1.001, 2.0, 100)[:, None]
    assert not reach.solve(far)[2].any()


def test_the_predictor_is_the_simulations_own_flight():
    n, dt = 150, 4e-3
    predictor = FlightPredictor(DEFAULT_BALL, n, dt)
    rng = np.random.default_rng(3)
    for _ in range(3):
        p = np.array([3.0, 0.0, 1.5]) + rng.uniform(-0.5, 0.5, 3)
        v = np.array([-8.0, 0.0, 3.0]) + rng.uniform(-1.0, 1.0, 3)
        states = predictor.predict(p, v).copy()
        flown = fly(Throw(np.zeros(1), p[None], v_release=v), n * dt, dt)
        assert states.shape == (n + 1, 9)
        np.testing.assert_array_equal(states, np.hstack([flown.p, flown.v, flown.a]))


def test_the_intercept_lies_on_the_predicted_flight_inside_reach_and_limits():
    for throw in THROWS[:2]:
        states = flight_states(throw)
        controller = InterceptController(ROBOT, LEARNED)
        commands = _feed(controller, states, 10)
        assert commands[-1][0].phase == "track", controller.failure
        t, p, v = controller.intercept
        # Planned from the ball of the cycle the plan was made in.
        _, miss = _on_prediction(states, controller._t_start, t, p)
        assert miss < 1e-12, (throw.name, miss)
        times, rows = _predicted(states, controller._t_start)
        np.testing.assert_array_equal(v, rows[int(np.argmin(np.abs(times - t))), 3:6])
        reach = controller.reach
        assert np.linalg.norm(p - reach.near.o) <= reach.r_max
        plan = controller._trajectory
        q_end, qd_end, _ = (np.array(x) for x in plan.at_time(plan.duration)[:3])
        assert np.all(q_end >= controller.shield.low) and np.all(q_end <= controller.shield.high)
        assert np.all(np.abs(qd_end) <= ROBOT.qd_max)
        # The plan ends with the hand at the intercept.
        np.testing.assert_allclose(ROBOT.catch_position(q_end), p, atol=1e-6)


def test_every_plan_stays_within_the_torque_limits_along_the_whole_plan():
    worst = []
    for throw in THROWS[:2]:
        states = flight_states(throw)
        controller = InterceptController(ROBOT, LEARNED)
        seen = set()
        for k, (_, plan) in enumerate(_feed(controller, states, 40)):
            if plan is None or id(plan) in seen:
                continue
            seen.add(id(plan))
            for t in np.linspace(0.0, plan.duration, 200):
                q, qd, qdd = (np.array(x) for x in plan.at_time(t)[:3])
                share = np.max(np.abs(ROBOT.inverse_dynamics(q, qd, qdd)) / ROBOT.tau_max)
                worst.append((float(share), throw.name, k, float(t), plan.duration))
    # Sampled densely, no plan is over its share of the limits anywhere: the controller
    # checks every phase's end exactly (rounded to 0.1 ms, a peak 3.5% over the limits was
    # missed on throw 1).
    peak = max(worst)
    assert peak[0] <= PLAN_TORQUE_SHARE + 1e-3, (
        "peak torque share {:.3f} ({} cycle {}, t {:.4f} of {:.4f} s)".format(*peak)
    )


def test_each_joint_plans_with_the_acceleration_its_own_torque_gives_against_gravity():
    controller = InterceptController(ROBOT, LEARNED)
    mass, gravity = ROBOT.mass_matrix(Q_READY), ROBOT.gravity(Q_READY)
    assert np.any(np.abs(gravity) > 0.03 * ROBOT.tau_max), "gravity acts at the ready pose"
    levels = controller._acceleration_levels(Q_READY)
    for effort, up, down in levels:
        # A share of what is left of the torque after gravity, each way.
        np.testing.assert_allclose(np.diag(mass) * up, effort * (ROBOT.tau_max - gravity))
        np.testing.assert_allclose(np.diag(mass) * down, effort * (ROBOT.tau_max + gravity))
    # At the highest level, joint i's up (down) acceleration alone takes all of its torque.
    _, up, down = levels[-1]
    np.testing.assert_allclose(np.diag(mass) * up + gravity, ROBOT.tau_max)
    np.testing.assert_allclose(-np.diag(mass) * down + gravity, -ROBOT.tau_max)


def test_a_plan_over_the_torque_share_on_one_joint_is_corrected_at_its_level():
    states = flight_states(THROWS[1])
    controller = InterceptController(ROBOT, LEARNED)
    tried, levels = [], set()
    set_accelerations, acceleration_levels = (
        controller._set_accelerations,
        controller._acceleration_levels,
    )

    def set_watched(up, down):
        tried.append((up.copy(), down.copy()))
        set_accelerations(up, down)

    def levels_watched(q):
        out = acceleration_levels(q)
        levels.update((tuple(u), tuple(d)) for _, u, d in out)
        return out

    controller._set_accelerations = set_watched
    controller._acceleration_levels = levels_watched
    _feed(controller, states, 40)
    assert controller._trajectory is not None
    corrected = [(u, d) for u, d in tried if (tuple(u), tuple(d)) not in levels]
    assert corrected, "no plan was corrected"
    # A correction scales some joints' limits, one way, and keeps the others'.
    for u, d in corrected:
        level = min(levels, key=lambda ud: np.abs(np.array(ud[0]) - u).sum())
        kept = np.isclose(u, level[0]) & np.isclose(d, level[1])
        assert np.all(u <= np.array(level[0]) + 1e-9) and np.all(d <= np.array(level[1]) + 1e-9)
        assert kept.any(), "a correction scaled every joint both ways"
    assert max(controller._inp.min_acceleration) < 0.0


def test_a_plan_is_kept_while_the_flight_passes_its_point_on_time():
    states = flight_states(THROWS[0])
    controller = InterceptController(ROBOT, LEARNED)
    commands = _feed(controller, states, 10)
    assert commands[-1][0].phase == "track"
    t_int = controller.intercept[0]
    now = states.t_s[9]
    times, rows = _predicted(states, now)
    # Only the flight matters, not whether a candidate sample lies near the intercept.
    assert controller._on_time(now, (times, rows[:, 0:3]))
    away = rows[:, 0:3] + np.array([0.0, 0.0, 2 * CAGE_M])
    assert not controller._on_time(now, (times, away))
    assert not controller._on_time(
        now, (times[times < t_int - 0.01], rows[times < t_int - 0.01, 0:3])
    )


def _deflected(throw, k0, degrees):
    states = flight_states(throw)
    turn = Deflection.about(states.t_s[k0], [0.0, 0.0, 1.0], np.radians(degrees))
    return states, flight_states(dataclasses.replace(throw, deflection=turn))


def test_a_re_plan_follows_a_deflection():
    throw, k0 = THROWS[0], 100
    original, deflected = _deflected(throw, k0, 8.0)
    assert np.linalg.norm(deflected.v[k0] - original.v[k0]) > 0.5  # turned at k0
    controller = InterceptController(ROBOT, LEARNED)
    _feed(controller, deflected, 140)
    assert controller.phase == "track", controller.failure
    t, p, _ = controller.intercept
    assert controller._t_start >= deflected.t_s[k0], "re-planned after the deflection"
    _, miss = _on_prediction(deflected, controller._t_start, t, p)
    k = int(np.argmin(np.abs(original.t_s - t)))
    away = float(np.linalg.norm(original.p[k] - p))
    assert miss < 1e-9 and away > 0.1, (miss, away)


def _first_intercept(states, start):
    """A fresh controller given the ball from sample ``start`` on: its first chosen
    intercept (t [s], distance from the shoulder [m]) and the cycle it came in, or None."""
    controller = InterceptController(ROBOT, LEARNED)
    controller.reset()
    o = controller.reach.near.o
    q, qd = Q_READY.copy(), np.zeros(ROBOT.nq)
    for k in range(start, len(states.t_s)):
        command = controller.step(states.t_s[k], _ball(states, k), JointState(q, qd))
        if controller.intercept is not None:
            t, p, _ = controller.intercept
            return t, float(np.linalg.norm(p - o)), k
        if command.phase not in ("wait", "track"):
            return None
        q, qd = command.q_des, command.qd_des
    return None


def test_a_ball_first_seen_late_is_intercepted_later_and_nearer_the_shoulder():
    throw = THROWS[2]
    states = flight_states(throw)
    o = InterceptController(ROBOT, LEARNED).reach.near.o
    late_k = int(np.argmax(np.linalg.norm(states.p - o, axis=1) <= 1.2))
    early = _first_intercept(states, 0)
    late = _first_intercept(states, late_k)
    assert early is not None
    assert late is not None, (
        f"first seen 1.2 m from the shoulder (t = {states.t_s[late_k]:.3f} s), the "
        "controller never chose an intercept"
    )
    assert late[1] <= early[1] and late[0] >= early[0], (early, late)


def test_every_controller_has_the_direct_controllers_hand():
    direct = make_controller("direct", ROBOT, LEARNED).config
    for name in CONTROLLERS:
        config = make_controller(name, ROBOT, LEARNED).config
        for setting in HAND:
            assert getattr(config, setting) == getattr(direct, setting), (name, setting)


def _assert_safe(command):
    assert np.all(np.isfinite(command.tau)) and np.all(np.isfinite(command.q_fingers))
    assert np.all(np.abs(command.tau) <= ROBOT.tau_max + 1e-9)
    assert np.all(np.isfinite(command.q_des)) and np.all(np.isfinite(command.qd_des))
    assert np.all(command.q_des >= ROBOT.q_min) and np.all(command.q_des <= ROBOT.q_max)


def test_the_oracle_without_a_true_flight_brakes_and_says_why():
    states = flight_states(THROWS[0])
    oracle = InterceptOracle(ROBOT, LEARNED)
    commands = [c for c, _ in _feed(oracle, states, 30)]  # no observe_flight: no truth
    # At rest, the brake ends in its first cycle: the arm holds where it is.
    assert "no true flight" in oracle.failure and oracle.t0_s is None
    assert all(c.phase in ("brake", "hold") for c in commands), [c.phase for c in commands]
    for command in commands:
        _assert_safe(command)


def test_the_oracle_catches_at_least_what_the_intercept_catches():
    # The costliest test here (six simulated throws, a few seconds each): keep it small.
    from catchmap.evaluation.episode import build_rig, run_throw

    caught = {}
    for name in ("intercept", "intercept-oracle"):
        rig = build_rig(controller_name=name)
        caught[name] = sum(run_throw(throw, rig).success for throw in THROWS)
    assert caught["intercept-oracle"] >= caught["intercept"], caught


def _ready(controller, states):
    """``controller`` reset for a throw of ``states`` (an oracle given its true flight)."""
    controller.reset()
    if isinstance(controller, InterceptOracle):
        controller.observe_flight(states)
    return controller


@pytest.mark.parametrize("cls", [InterceptController, InterceptOracle])
def test_a_controller_copies_before_a_throw_and_after_reset(cls):
    states = flight_states(THROWS[0])
    controller = _ready(cls(ROBOT, LEARNED), states)
    copies = [pickle.loads(pickle.dumps(controller)), copy.deepcopy(controller)]
    for twin in copies:  # a copy steps as the original does
        mine = [c for c, _ in _feed(controller, states, 5, reset=False)]
        theirs = [c for c, _ in _feed(twin, states, 5, reset=False)]
        for a, b in zip(mine, theirs, strict=True):
            np.testing.assert_array_equal(a.tau, b.tau)
        _ready(controller, states)
    _feed(controller, states, 3, reset=False)
    with pytest.raises(TypeError, match="cannot be copied"):
        pickle.dumps(controller)  # its plan under way
    _ready(controller, states)
    _feed(_ready(copy.deepcopy(controller), states), states, 3, reset=False)


def test_step_never_raises_on_garbage():
    states = flight_states(THROWS[0])
    nan3 = np.full(3, np.nan)
    garbage = BallState(0.0, nan3, nan3, nan3)
    ready = JointState(Q_READY.copy(), np.zeros(ROBOT.nq))
    broken = JointState(np.full(ROBOT.nq, np.nan), np.full(ROBOT.nq, np.nan))
    for cls in (InterceptController, InterceptOracle):
        controller = _ready(cls(ROBOT, LEARNED), states)
        _assert_safe(controller.step(0.0, garbage, ready))  # waiting
        tracking = _feed(controller, states, 5, reset=False)
        assert controller.phase == "track", controller.failure
        time_s = states.t_s[5]
        _assert_safe(controller.step(time_s, garbage, JointState(*_last_reference(tracking))))
        # A garbage ball is no measurement, not a fault: nothing raised inside (the guard
        # would turn a raise into a finite "fault" command, which _assert_safe accepts).
        assert controller.phase == "track" and "raised" not in controller.failure
        _assert_safe(controller.step(time_s + 1e-3, _ball(states, 6), broken))
        _assert_safe(controller.step(time_s + 2e-3, garbage, broken))


def _last_reference(out):
    command = out[-1][0]
    return command.q_des, command.qd_des


from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from test_safety import episodes  # noqa: E402  (the direct controller's fuzzing strategies)

FUZZED = {cls: cls(ROBOT, LEARNED) for cls in (InterceptController, InterceptOracle)}


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(episodes(), st.booleans())
def test_intercept_step_never_raises_and_commands_stay_finite_and_within_limits(episode, oracle):
    """Fuzzed balls and joints (test_safety's episodes): finite commands within the limits,
    and no exception inside (a guarded raise would read "raised" in the failure)."""
    controller = FUZZED[InterceptOracle if oracle else InterceptController]
    controller.reset()
    if oracle:
        controller.observe_flight(flight_states(THROWS[0]))
    for k, ball, joints in episode:
        _assert_safe(controller.step(k * 1e-3, ball, joints))
        assert "raised" not in controller.failure, controller.failure


@pytest.mark.parametrize(
    "settings",
    [
        {"hold_speed_mps": -1.0},
        {"hold_speed_mps": math.nan},
        {"plan_torque_share": 0.0},
        {"plan_torque_share": 1.01},
        {"plan_torque_share": math.nan},
    ],
)
def test_settings_out_of_range_are_refused_by_name(settings):
    name = next(iter(settings))
    with pytest.raises(InvalidParameter, match=name):
        InterceptController(ROBOT, LEARNED, **settings)
