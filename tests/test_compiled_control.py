"""The direct controller's compiled cycles (control/compiled.c) against the Python they stand
in for: the same command and the same state after it, cycle by cycle, for closed-loop
throws, for joint states a real arm's sensors could send at rest, and for references and
arm states in and beyond the limits."""

import dataclasses
import math

import numpy as np
import pytest

from catchmap.ball.scenarios import generate_throws
from catchmap.control import compiled as compiled_control
from catchmap.control.servo import Reference
from catchmap.control.types import BallState, Command, JointState
from catchmap.evaluation.episode import build_rig, run_throw, simulate

pytestmark = pytest.mark.skipif(compiled_control.library() is None, reason="no compiled rest cycle")


def _rigs():
    compiled, python = build_rig(vision="ideal"), build_rig(vision="ideal")
    python.controller._compiled = None
    assert compiled.controller._compiled is not None
    return compiled, python


def _counting(controller, name: str = "hold") -> list:
    """Whether the compiled ``hold`` (or ``servo``) answered, call by call."""
    answered, call = [], getattr(controller._compiled, name)

    def counted(*args):
        result = call(*args)
        answered.append(result is not None)
        return result

    setattr(controller._compiled, name, counted)
    return answered


def _recording(controller) -> list:
    """The commands of every cycle, each with the state the cycle left."""
    commands, step = [], controller.step

    def recorded(*args):
        command = step(*args)
        commands.append((command, _state(controller)))
        return command

    controller.step = recorded
    return commands


def _same_command(a: Command, b: Command) -> bool:
    for field in dataclasses.fields(Command):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            # bit for bit: signed zeros and NaNs too
            if not (x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()):
                return False
        elif x != y:
            return False
    return True


def _bits(x):
    """An array as its bytes (signed zeros and NaNs compared too); other values as they are."""
    return x.tobytes() if isinstance(x, np.ndarray) else x


def _state(controller) -> tuple:
    """What a cycle leaves behind in the controller, its guard (its last command too), its
    shield, its hand and its mapping's buffers, arrays bit for bit."""
    guard, shield, hand, fast = (
        controller._guard,
        controller.shield,
        controller.hand,
        controller.fast,
    )
    last, track, command = shield._last, controller._last, guard._command_last
    mapping = (fast.q, fast.qd, fast.qdd, fast.tau, fast.q_map, fast._residual, fast.qd_map)
    return tuple(
        _bits(x)
        for x in (
            controller.phase,
            controller.failure,
            controller._catch_fraction,
            guard.fault,
            guard._t_last,
            guard._q_last,
            None if command is None else repr([_bits(v) for v in dataclasses.astuple(command)]),
            None if last is None else repr([_bits(x) for x in (last.q, last.qd, last.qdd)]),
            shield.engaged,
            shield.stopping,
            shield.stopped_for,
            shield._braking,
            hand.settled,
            hand.t_close_s,
            hand._target,
            hand._goal,
            controller._s_prev,
            controller._t_ball,
            controller.t_catch_s,
            controller._qdd_des,
            None if track is None else repr([_bits(x) for x in track]),
            repr([_bits(x) for x in mapping]),
            controller._premapped,
        )
    )


@pytest.mark.parametrize("family", ["paper", "deflect", "lob", "late"])
def test_closed_loop_throws_are_the_python_cycles_bit_for_bit(family):
    compiled, python = _rigs()
    answered = _counting(compiled.controller)
    servo_answered = _counting(compiled.controller, "servo")
    track_answered = _counting(compiled.controller, "track")
    for throw in generate_throws(3, seed=23, scenario=family):
        commands = _recording(compiled.controller), _recording(python.controller)
        records = [repr(dataclasses.asdict(run_throw(throw, rig))) for rig in (compiled, python)]
        assert records[0] == records[1]
        assert len(commands[0]) == len(commands[1])
        for (a, state_a), (b, state_b) in zip(*commands, strict=True):
            assert _same_command(a, b) and state_a == state_b
        for rig in (compiled, python):
            del rig.controller.step  # the recording wrapper
    if family in ("paper", "deflect"):  # caught: most cycles at rest
        assert sum(answered) > 500
    assert sum(servo_answered) > 50  # following, braking (tracking's own: in track)
    # Late throws are seen briefly (and often declined); at the catch the Python runs.
    assert sum(track_answered) > (50 if family == "late" else 300) and not all(track_answered)


def _at_rest(rig):
    throw = generate_throws(1, seed=31)[0]
    simulate(rig, throw)
    assert rig.controller.phase == "hold"
    return rig.sim.arm_state()


def _joint_states(q_rest, robot, rng):
    """Joint states at rest and the odd ones: near and past the limits, moving out at
    speed, beyond the guard's bounds, NaN and inf, other types and shapes."""
    for k in range(400):
        q = q_rest + rng.normal(scale=0.01, size=4)
        qd = rng.normal(scale=0.02, size=4)
        kind = k % 10
        if kind == 1:
            j = rng.integers(4)
            q[j] = robot.q_max[j] - rng.uniform(0.0, 0.05)
            qd[j] = rng.uniform(0.0, 3.0)
        elif kind == 2:
            qd = rng.normal(scale=5.0, size=4)
        elif kind == 3:
            q[rng.integers(4)] = [math.nan, math.inf, 7.0, -7.0][k // 10 % 4]
        elif kind == 4:
            qd[rng.integers(4)] = [math.nan, -math.inf, 250.0, 1e300][k // 10 % 4]
        elif kind == 5:
            yield JointState(q.tolist(), qd), k
            continue
        elif kind == 6:
            yield JointState(q.astype(np.float32), qd), k
            continue
        elif kind == 7 and k == 7:
            yield JointState(q[:3], qd), k
            continue
        yield JointState(q, qd), k


@pytest.mark.parametrize("seed", [0, 1])
def test_odd_joint_states_at_rest_are_the_python_cycles(seed):
    compiled, python = _rigs()
    q_rest, _ = _at_rest(compiled)
    _at_rest(python)
    answered = _counting(compiled.controller)
    rng = np.random.default_rng(seed)
    t = 2.0
    for joints, k in _joint_states(q_rest, compiled.robot, rng):
        t += 1e-3 if k % 50 else -5e-3  # now and then a time that goes backwards
        a = compiled.controller.step(t, None, joints)
        b = python.controller.step(t, None, joints)
        assert _same_command(a, b), k
        assert _state(compiled.controller) == _state(python.controller), k
        assert np.all(np.isfinite(a.tau)) and np.all(np.abs(a.tau) <= compiled.robot.tau_max)
    assert any(answered) and not all(answered)
    assert compiled.controller.phase in ("hold", "fault")


def test_a_shield_that_holds_a_joint_back_is_left_to_python():
    compiled, python = _rigs()
    q_rest, _ = _at_rest(compiled)
    _at_rest(python)
    answered = _counting(compiled.controller)
    robot = compiled.robot
    q = q_rest.copy()
    q[1] = robot.q_max[1] - 0.02
    qd = np.array([0.0, 2.0, 0.0, 0.0])  # cannot stop inside the limit
    for k in range(30):
        joints = JointState(q, qd) if k < 3 else JointState(q_rest, np.zeros(4))
        a = compiled.controller.step(3.0 + 1e-3 * k, None, joints)
        b = python.controller.step(3.0 + 1e-3 * k, None, joints)
        assert _same_command(a, b) and _state(compiled.controller) == _state(python.controller)
    assert not any(answered[:3])


def test_the_servo_on_a_passing_reference_is_the_shields_and_servos():
    """Over references and arm states inside, near and beyond the limits, moving fast, NaN:
    the compiled servo answers exactly where the shield's own first test passes (its
    ``_passes``; where that fails, shape() looks closer, in Python) and the torque is
    finite, with the Python's torque, and leaves the shield as shape() does."""
    compiled, python = _rigs()
    a, b = compiled.controller, python.controller
    robot, rng = a.robot, np.random.default_rng(4)
    low, high = robot.q_min, robot.q_max
    answered = 0
    for k in range(3000):
        q_ref = rng.uniform(low - 0.1, high + 0.1)
        qd_ref = rng.normal(scale=[0.5, 2.0, 8.0][k % 3], size=4)
        q = np.clip(q_ref + rng.normal(scale=0.02, size=4), low - 0.05, high + 0.05)
        qd = qd_ref + rng.normal(scale=0.5, size=4)
        tau_ff = rng.normal(scale=100.0, size=4)
        if k % 97 == 5:
            (q_ref, qd_ref, q, qd, tau_ff)[k % 5][k % 4] = math.nan
        ref = Reference(q_ref, qd_ref, np.zeros(4))
        for controller in (a, b):
            controller.shield.reset()
        tau = a._compiled.servo(ref, tau_ff, q, qd)
        first_test = b.shield._passes(ref, q, qd)
        shaped_ref, shaped = b.shield.shape(ref, q, qd)
        expected = b.servo.torque(tau_ff, q_ref, qd_ref, q, qd)
        assert (tau is not None) == (first_test and np.all(np.isfinite(expected))), k
        if tau is not None:
            answered += 1
            assert shaped_ref is ref and not shaped, k
            assert np.array_equal(tau, expected) and tau.dtype == expected.dtype, k
            assert _state(a) == _state(b), k
    assert 300 < answered < 2700


class _FailingSensor:
    valid = True

    @property
    def t_s(self):
        raise RuntimeError("sensor read failed")


def test_odd_balls_and_signed_zeros_at_rest_are_the_python_cycles():
    """At rest the ball is not read, so a ball the guard would refuse changes nothing; a
    finger target of -0.0 at a limit of +0.0 is clipped as NumPy clips it (to +0.0)."""
    compiled, python = _rigs()
    q_rest, _ = _at_rest(compiled)
    _at_rest(python)
    answered = _counting(compiled.controller)
    balls = [
        None,
        BallState(10**400, np.zeros(3), np.zeros(3), np.zeros(3)),
        BallState(0.0, [10**400, 0, 0], np.zeros(3), np.zeros(3)),
        _FailingSensor(),
    ]
    for k, ball in enumerate(balls):
        for rig in (compiled, python):
            rig.controller.hand._target[0] = -0.0 if k % 2 else 0.0
        joints = JointState(q_rest.copy(), np.zeros(4))
        a = compiled.controller.step(4.0 + 1e-3 * k, ball, joints)
        b = python.controller.step(4.0 + 1e-3 * k, ball, joints)
        assert _same_command(a, b) and _state(compiled.controller) == _state(python.controller)
        assert np.signbit(a.q_fingers[0]) == np.signbit(b.q_fingers[0]), k
    assert all(answered)


def test_a_pickled_controller_has_its_compiled_cycles_again():
    import pickle

    from catchmap.control.direct import CatchController

    rig = build_rig(vision="ideal")
    controller = CatchController(rig.robot, rig.controller.learned, use_fast=False)
    copy = pickle.loads(pickle.dumps(controller))
    assert copy._compiled is not None and copy._compiled.controller is copy
    copy.phase = controller.phase = "hold"
    joints = JointState(np.array(controller.q_ready), np.zeros(4))
    assert _same_command(copy.step(0.0, None, joints), controller.step(0.0, None, joints))


def _tracked_inputs(rig, throw) -> list:
    """(phase, t, ball, joints) of every cycle of a throw: the controller's phase as the cycle
    began, and what it was given."""
    inputs, controller = [], rig.controller
    step = controller.step

    def recorded(t, ball, joints):
        inputs.append((controller.phase, t, ball, JointState(joints.q.copy(), joints.qd.copy())))
        return step(t, ball, joints)

    controller.step = recorded
    simulate(rig, throw)
    del controller.step
    return inputs


def _odd_ball(ball: BallState, joints: JointState, robot, kind: int, rng):
    """The ball as a sensor could send it: NaN, beyond the guard's bounds, other types, not
    valid, none; or placed at the palm's borders, where the C leaves the test to Pinocchio."""
    p, v, a = ball.p.copy(), ball.v.copy(), ball.a.copy()
    if kind == 1:
        p[rng.integers(3)] = math.nan
    elif kind == 2:
        v[rng.integers(3)] = [101.0, math.inf, -1e300][rng.integers(3)]
    elif kind == 3:
        return BallState(ball.t_s, p.tolist(), v, a)
    elif kind == 4:
        return BallState(ball.t_s, p, v.astype(np.float32), a)
    elif kind == 5:
        return BallState(ball.t_s, p, v, a, valid=False)
    elif kind == 6:
        return None
    elif kind == 7:
        return BallState([int(ball.t_s), math.nan, -math.inf][rng.integers(3)], p, v, a)
    elif kind in (8, 9):
        origin, axes = robot.catch_pose(joints.q)
        out = [1e-10, -1e-10, 0.0][rng.integers(3)] if kind == 8 else -0.01
        side = rng.uniform(0.0, 0.02) if kind == 8 else 0.03 + rng.choice([-1e-10, 1e-10])
        p = origin + out * axes[:, 2] + side * axes[:, 0]
    return BallState(ball.t_s, p, v, a)


def _odd_input(t, ball, joints, robot, kind: int, rng):
    """One cycle's inputs made odd: the ball (see _odd_ball), the joints (NaN, inf, beyond
    the guard's bounds, a list), or the time (backwards, not a float, NaN)."""
    if kind < 10:
        return t, _odd_ball(ball, joints, robot, kind, rng), joints
    if kind == 10:
        q, qd = joints.q.copy(), joints.qd.copy()
        (q, qd)[rng.integers(2)][rng.integers(4)] = rng.choice([math.nan, math.inf, 7.0, 250.0])
        return t, ball, JointState(q if rng.uniform() < 0.5 else q.tolist(), qd)
    odd_times = [t - 5e-3, t - 1e-3, np.float64(t), math.nan, math.inf, -math.inf]
    return odd_times[rng.integers(len(odd_times))], ball, joints


@pytest.mark.parametrize("seed", [0, 1])
def test_odd_inputs_while_tracking_are_the_python_cycles(seed):
    """A throw tracked up to a cycle, then an odd input (see _odd_input) and the throw's
    own inputs for a few cycles more: the same commands and states as the Python's, cycle by
    cycle, 80 times; a fifth of them with the hand disabled (an experiment without one)."""
    compiled, python = _rigs()
    inputs = _tracked_inputs(python, generate_throws(1, seed=40 + seed)[0])
    tracking = [k for k, cycle in enumerate(inputs) if cycle[0] == "track"]
    answered = _counting(compiled.controller, "track")
    rng = np.random.default_rng(seed)
    for trial in range(80):
        odd_at = int(rng.choice(tracking[1:]))
        for rig in (compiled, python):
            rig.controller.reset()
            rig.controller.hand.enabled = trial % 5 != 4
        for k, (_, t, ball, joints) in enumerate(inputs[: odd_at + 4]):
            if k == odd_at:
                t, ball, joints = _odd_input(t, ball, joints, compiled.robot, trial % 12, rng)
            a = compiled.controller.step(t, ball, joints)
            b = python.controller.step(t, ball, joints)
            assert _same_command(a, b), (trial, k)
            assert _state(compiled.controller) == _state(python.controller), (trial, k)
    assert any(answered) and not all(answered)


def test_the_compiled_catch_pose_is_pinocchios():
    """The C forward kinematics of the catch frame (the on-palm test's) against Pinocchio's,
    within and far beyond the joint limits."""
    rig = build_rig(vision="ideal")
    robot, settings = rig.robot, rig.controller._compiled._settings
    lib, pose = compiled_control.library(), np.zeros(12)
    rng = np.random.default_rng(7)
    for q in rng.uniform(-2 * np.pi, 2 * np.pi, size=(2000, 4)):
        lib.cm_catch_pose(settings.ctypes.data, q.ctypes.data, pose.ctypes.data)
        origin, axes = robot.catch_pose(q)
        assert np.max(np.abs(pose[9:] - origin)) < 1e-14
        assert np.max(np.abs(pose[:9] - axes.reshape(-1))) < 1e-14


def test_a_tracking_cycle_that_raises_after_its_c_ran_is_the_guards_fault():
    """An exception after the compiled tracking cycle has run the mapping (here injected
    into the guard's bookkeeping) is not answered by running the cycle again: the guard
    latches its fault, as it does when the Python cycle raises, with the same command."""
    compiled, python = _rigs()
    inputs = _tracked_inputs(python, generate_throws(1, seed=44)[0])
    at = [k for k, cycle in enumerate(inputs) if cycle[0] == "track"][20]
    for rig in (compiled, python):
        rig.controller.reset()

    def raising(*args, **kwargs):
        raise MemoryError("injected")

    for k, (_, t, ball, joints) in enumerate(inputs[: at + 10]):
        if k == at:
            compiled.controller._guard.passed = raising  # in the compiled cycle's last step
            python.controller.hand.targets = raising  # in the Python cycle's
        a = compiled.controller.step(t, ball, joints)
        b = python.controller.step(t, ball, joints)
        assert _same_command(a, b), k
        if k >= at:
            assert a.phase == "fault" and compiled.controller.phase == "fault"
            assert compiled.controller.failure == python.controller.failure
            assert "MemoryError: injected" in compiled.controller.failure


@pytest.mark.parametrize(
    "changes",
    [{"on_palm_m": 0.0}, {"hand": False}, {"close_lead_s": 0.03}, {"decline_ratio": 1.2}],
)
def test_the_compiled_cycles_follow_the_controllers_settings(changes):
    """Closed-loop throws with other settings (no on-palm test, no hand, an earlier hand, a
    lower decline ratio): the compiled cycles' commands and states are the Python's."""
    from catchmap.control.direct import ControllerConfig

    config = ControllerConfig(**changes)
    compiled, python = (
        build_rig(vision="ideal", config=config),
        build_rig(vision="ideal", config=config),
    )
    python.controller._compiled = None
    answered = _counting(compiled.controller, "track")
    families = ("paper", "late", "lob")
    for throw in [t for f in families for t in generate_throws(2, seed=29, scenario=f)]:
        commands = _recording(compiled.controller), _recording(python.controller)
        records = [repr(dataclasses.asdict(run_throw(throw, rig))) for rig in (compiled, python)]
        assert records[0] == records[1]
        for (a, state_a), (b, state_b) in zip(*commands, strict=True):
            assert _same_command(a, b) and state_a == state_b
        for rig in (compiled, python):
            del rig.controller.step
    assert sum(answered) > 50
