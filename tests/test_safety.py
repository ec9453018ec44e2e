"""A controller safe to put on a real arm: whatever it is given, step() never raises and
commands finite torques within the limits and finite finger targets."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from catchmap.arm.robot import Q_READY, Robot
from catchmap.ball.flight import acceleration
from catchmap.ball.scenarios import generate_throws
from catchmap.control.direct import CatchController
from catchmap.control.types import BallState, JointState
from catchmap.mapping.learned import load_default_mapping

ROBOT = Robot()
CONTROLLER = CatchController(ROBOT, load_default_mapping(ROBOT))
THROW = generate_throws(1, seed=0)[0]
V0 = THROW.v_release

bad_float = st.sampled_from([np.nan, np.inf, -np.inf, 1e300, -1e300, 0.0])
vector = st.one_of(
    st.tuples(*[st.floats(-5, 5)] * 3).map(np.array),
    st.tuples(bad_float, st.floats(-5, 5), st.floats(-5, 5)).map(np.array),
    st.just(np.full(3, 1e9)),
)


@st.composite
def ball_states(draw, k):
    kind = draw(st.sampled_from(["flight", "flight", "none", "invalid", "garbage", "jump"]))
    t = draw(st.sampled_from([k * 1e-3, k * 1e-3, 0.0, -1.0, np.nan, 1e9]))
    if kind == "none":
        return None
    k_flight = min(k, len(THROW.t_s) - 1)
    p = THROW.p_world[k_flight]
    if kind == "flight":
        return BallState(t, p, V0, acceleration(V0))
    if kind == "invalid":
        return BallState(t, np.full(3, np.nan), np.full(3, np.nan), np.full(3, np.nan), False)
    if kind == "jump":
        return BallState(t, p + draw(vector), V0 * draw(st.floats(-3, 3)), acceleration(V0))
    return BallState(t, draw(vector), draw(vector), draw(vector), True)


@st.composite
def joint_states(draw):
    kind = draw(st.sampled_from(["ready", "ready", "noisy", "bad", "beyond"]))
    q, qd = Q_READY.copy(), np.zeros(4)
    if kind == "noisy":
        q = q + np.array(draw(st.tuples(*[st.floats(-0.5, 0.5)] * 4)))
        qd = np.array(draw(st.tuples(*[st.floats(-30, 30)] * 4)))
    elif kind == "bad":
        q[draw(st.integers(0, 3))] = draw(bad_float)
        qd[draw(st.integers(0, 3))] = draw(bad_float)
    elif kind == "beyond":
        q = q + np.array(draw(st.tuples(*[st.floats(-4, 4)] * 4)))
    return JointState(q, qd)


@st.composite
def episodes(draw):
    n = draw(st.integers(60, 120))
    return [(k, draw(ball_states(k)), draw(joint_states())) for k in range(n)]


CYCLES = {"n": 0}


@settings(max_examples=180, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(episodes())
def test_step_never_raises_and_commands_stay_finite_and_within_limits(episode):
    CONTROLLER.reset()
    for k, ball, joints in episode:
        time_s = ball.t_s if ball is not None and k % 7 == 3 else k * 1e-3
        command = CONTROLLER.step(time_s, ball, joints)
        assert np.all(np.isfinite(command.tau)), command
        assert np.all(np.abs(command.tau) <= ROBOT.tau_max + 1e-9)
        assert np.all(np.isfinite(command.q_fingers))
        assert np.all(np.isfinite(command.q_des)) and np.all(np.isfinite(command.qd_des))
        # The reference never leaves the joint limits, nor the speed limits.
        assert np.all(command.q_des >= ROBOT.q_min) and np.all(command.q_des <= ROBOT.q_max)
        assert np.all(np.abs(command.qd_des) <= ROBOT.qd_max + 1e-9)
        CYCLES["n"] += 1


def test_the_property_test_ran_ten_thousand_cycles():
    """Its examples drove this many cycles: counted where the property test ran before
    (the file's order), else by running it here (run alone, or in another order)."""
    if CYCLES["n"] == 0:
        test_step_never_raises_and_commands_stay_finite_and_within_limits()
    assert CYCLES["n"] >= 10_000, CYCLES["n"]


def _track(controller, ball_at, steps):
    controller.reset()
    commands = []
    for k in range(steps):
        commands.append(
            controller.step(k * 1e-3, ball_at(k), JointState(Q_READY.copy(), np.zeros(4)))
        )
    return commands


def test_a_joint_state_that_is_not_finite_latches_a_safe_hold():
    controller = CatchController(ROBOT, load_default_mapping(ROBOT))
    command = controller.step(0.0, None, JointState(np.full(4, np.nan), np.zeros(4)))
    assert command.phase == "fault" and "joint state" in command.failure
    np.testing.assert_allclose(command.tau, ROBOT.gravity(Q_READY), atol=1e-9)
    later = controller.step(0.001, None, JointState(Q_READY.copy(), np.zeros(4)))
    assert later.phase == "fault", "a fault holds until the next reset"
    controller.reset()
    assert controller.step(0.002, None, JointState(Q_READY.copy(), np.zeros(4))).phase == "wait"


def test_a_nan_velocity_with_valid_true_is_no_measurement():
    controller = CatchController(ROBOT, load_default_mapping(ROBOT))
    p = THROW.p_world[0]
    bad = BallState(0.0, p, np.array([np.nan, 0.0, 0.0]), np.zeros(3))
    command = controller.step(0.0, bad, JointState(Q_READY.copy(), np.zeros(4)))
    assert command.phase == "wait" and np.all(np.isfinite(command.tau))


def test_a_ball_first_seen_on_the_catching_surface_does_not_raise():
    controller = CatchController(ROBOT, load_default_mapping(ROBOT))
    near = BallState(
        0.0, ROBOT.catch_position(np.array([0.0, 0.5, 0.0, np.pi / 2])), V0, acceleration(V0)
    )
    command = controller.step(0.0, near, JointState(Q_READY.copy(), np.zeros(4)))
    assert np.all(np.isfinite(command.tau)) and np.all(np.abs(command.tau) <= ROBOT.tau_max)
    assert command.failure or command.phase == "track"


@pytest.mark.parametrize("speed", [1e3, 1e5])
def test_a_huge_ball_velocity_does_not_break_the_controller(speed):
    controller = CatchController(ROBOT, load_default_mapping(ROBOT))
    ball = BallState(0.0, THROW.p_world[0], np.array([-speed, 0.0, 0.0]), np.zeros(3))
    command = controller.step(0.0, ball, JointState(Q_READY.copy(), np.zeros(4)))
    assert np.all(np.isfinite(command.tau)) and np.all(np.abs(command.tau) <= ROBOT.tau_max)


def _estimator_on(states, corrupt):
    from catchmap.perception.estimator import BallEstimator

    estimator = BallEstimator()
    for k in range(len(states.t_s)):
        t, p = corrupt(k, states.t_s[k], states.p[k])
        estimator.update(t, p)
    return estimator


@pytest.fixture(scope="module")
def states():
    from catchmap.ball.flight import flight_states

    return flight_states(THROW)


def test_an_outlier_among_the_first_samples_does_not_poison_the_track(states):
    def corrupt(k, t, p):
        return t, p + (np.array([1000.0, 0, 0]) if k == 1 else 0.0)

    estimator = _estimator_on(states, corrupt)
    assert estimator.confirmed and np.all(np.isfinite(estimator.x))
    est = estimator.state_at(states.t_s[-1])
    assert est.valid and np.linalg.norm(est.p - states.p[-1]) < 0.02


def test_stamps_out_of_order_are_rejected_and_the_track_stays_right(states):
    def corrupt(k, t, p):
        return (t - 0.002, p) if k % 10 == 5 else (t, p)

    estimator = _estimator_on(states, corrupt)
    assert estimator.confirmed and estimator.rejected > 0
    est = estimator.state_at(states.t_s[-1])
    assert est.valid and np.linalg.norm(est.p - states.p[-1]) < 0.02


def test_state_at_refuses_what_it_cannot_answer(states):
    estimator = _estimator_on(states, lambda k, t, p: (t, p))
    t = estimator.t_s
    assert estimator.state_at(t).valid
    assert not estimator.state_at(t - 0.05).valid, "the past is not kept"
    assert not estimator.state_at(t + 10.0).valid, "too far ahead"
    assert not estimator.state_at(float("nan")).valid
    assert estimator.update(float("nan"), states.p[0]) is False


class _FailingSensor:
    """A ball state whose fields raise when read (a sensor driver that fails)."""

    valid = True

    @property
    def t_s(self):
        raise RuntimeError("sensor read failed")


@pytest.mark.parametrize(
    "ball",
    [
        BallState(10**400, np.zeros(3), np.zeros(3), np.zeros(3)),
        BallState(0.0, [10**400, 0, 0], np.zeros(3), np.zeros(3)),
        _FailingSensor(),
    ],
    ids=["time beyond a float", "position beyond a float", "failing sensor"],
)
def test_fields_that_cannot_be_floats_are_no_measurement(ball):
    controller = CatchController(ROBOT, load_default_mapping(ROBOT))
    for k in range(3):
        command = controller.step(k * 1e-3, ball, JointState(Q_READY.copy(), np.zeros(4)))
        assert command.phase == "wait" and not command.failure
    command = controller.step(10**400, None, JointState(Q_READY.copy(), np.zeros(4)))
    assert command.phase == "wait" and np.all(np.isfinite(command.tau))


class _RaisingJoints:
    """A joint sensor whose driver raises ``error`` when its angles are read."""

    def __init__(self, error: Exception) -> None:
        self.error = error

    @property
    def q(self):
        raise self.error

    qd = q


@pytest.mark.parametrize(
    "error", [RuntimeError("bus fault"), ValueError("bad frame"), KeyError("q"), OSError(5, "I/O")]
)
@pytest.mark.parametrize("phase", ["wait", "hold"])
def test_a_joint_sensor_that_raises_latches_the_fault_and_keeps_the_compiled_cycles(error, phase):
    """Issue 27, C1: anything but AttributeError from the sensor went through step(), and
    the compiled cycles were switched off for the controller's life."""
    controller = CatchController(ROBOT, load_default_mapping(ROBOT))
    compiled = controller._compiled
    controller.phase = phase
    command = controller.step(0.0, None, _RaisingJoints(error))
    assert command.phase == "fault" and "joint state" in command.failure
    assert np.all(np.isfinite(command.tau)) and np.all(np.abs(command.tau) <= ROBOT.tau_max)
    assert controller._compiled is compiled and compiled is not None
    controller.reset()
    controller.phase = "hold"
    command = controller.step(0.001, None, JointState(Q_READY.copy(), np.zeros(4)))
    assert command.phase == "hold"


def _ball_at(k: int) -> BallState:
    k = min(k, len(THROW.t_s) - 1)
    return BallState(k * 1e-3, THROW.p_world[k], V0, acceleration(V0))


def _same(a, b) -> bool:
    arrays = ("tau", "q_fingers", "q_des", "qd_des")
    same = all(np.array_equal(getattr(a, n), getattr(b, n)) for n in arrays)
    return same and (a.phase, a.failure, a.started) == (b.phase, b.failure, b.started)


@pytest.mark.parametrize("name", ["direct", "direct0", "predictive", "predict-once"])
@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_controller_copies_and_its_copy_steps_as_it_does(name, how):
    """Issue 27, C2: CasADi's and Ruckig's objects made every controller impossible to
    pickle or deep-copy."""
    import copy
    import pickle

    from catchmap.control.registry import make_controller

    def copied(controller):
        if how == "pickle":
            return pickle.loads(pickle.dumps(controller))
        return copy.deepcopy(controller)

    joints = JointState(Q_READY.copy(), np.zeros(4))
    controller = make_controller(name, ROBOT, load_default_mapping(ROBOT))
    twin = copied(controller)  # as built
    for k in range(40):
        assert _same(
            twin.step(k * 1e-3, _ball_at(k), joints), controller.step(k * 1e-3, _ball_at(k), joints)
        )
    if name.startswith("direct"):  # the mapping's tracking, mid-throw
        assert controller.phase == "track"
        twin = copied(controller)
        for k in range(40, 80):
            a = controller.step(k * 1e-3, _ball_at(k), joints)
            assert _same(twin.step(k * 1e-3, _ball_at(k), joints), a)
    controller.reset()
    twin = copied(controller)  # between throws
    for k in range(20):
        assert _same(
            twin.step(k * 1e-3, _ball_at(k), joints), controller.step(k * 1e-3, _ball_at(k), joints)
        )


@pytest.mark.parametrize("name", ["direct", "predictive"])
def test_a_controller_mid_trajectory_says_how_to_get_one_instead(name):
    import copy

    from catchmap.control.registry import make_controller

    controller = make_controller(name, ROBOT, load_default_mapping(ROBOT))
    joints = JointState(Q_READY.copy(), np.zeros(4))
    for k in range(10):
        controller.step(k * 1e-3, _ball_at(k), joints)
    for k in range(10, 60):  # the ball lost: the arm brakes (a Ruckig trajectory)
        controller.step(k * 1e-3, None, joints)
    assert controller.phase in ("brake", "hold")
    with pytest.raises(
        TypeError,
        match=r"copied while its (brake|hold) phase is under way.*"
        r"catchmap\.control\.registry\.make_controller",
    ):
        copy.deepcopy(controller)
