"""Hostile inputs at run time, generated (issue 27): recorded flights whose ball jumps,
teleports or flies huge but stays inside the file reader's bounds; a scene MuJoCo finds
unstable; joint sensors that raise or return garbage; campaign streams with mutated lines.
Each throw is recorded (a catch, or a reason such as ``error`` with a one-line
description) and its run ends; ``step()`` never raises and commands finite torques within
the limits; a stream is resumed only if every line is what a stream holds, else refused in
one line naming the file."""

import json
import math
from dataclasses import replace
from functools import cache

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from catchmap.arm.robot import Q_READY
from catchmap.ball.scenarios import generate_throws
from catchmap.ball.throw import Throw
from catchmap.ball.throw_file import read_throw, write_throw
from catchmap.control.registry import make_controller
from catchmap.control.types import JointState
from catchmap.errors import CatchmapError, SimulationError, ThrowFileError
from catchmap.evaluation.campaign import Finished, RecordStream, Runner
from catchmap.evaluation.episode import simulate
from catchmap.evaluation.monitor import MISS_REASONS
from catchmap.evaluation.record import ThrowRecord, record_dict

REASONS = ("", *MISS_REASONS, "unreachable", "error")
BASE = generate_throws(1, seed=4)[0]


@cache
def runner() -> Runner:
    """One rig for every simulated example (ideal vision: what the simulation is)."""
    return Runner({"profile": "highspeed", "vision": "ideal"})


class Checked:
    """A controller whose every command is checked (finite, within the limits); what is
    wrong is kept, for an exception inside a throw would become its ``error`` record."""

    def __init__(self, controller, robot) -> None:
        self.controller, self.robot, self.wrong = controller, robot, []

    @property
    def watching(self) -> bool:
        return self.controller.watching

    def reset(self) -> None:
        self.controller.reset()

    def step(self, time_s, ball, joints):
        command = self.controller.step(time_s, ball, joints)
        tau, fingers = np.asarray(command.tau), np.asarray(command.q_fingers)
        if not (np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= self.robot.tau_max)):
            self.wrong.append(("tau", time_s, tau))
        if not np.all(np.isfinite(fingers)):
            self.wrong.append(("fingers", time_s, fingers))
        return command


def _assert_recorded(record: ThrowRecord, name: str, raised: str = "SimulationError: throw "):
    """A throw's record, strict JSON, its reason one a record has; an error is one line
    that starts with ``raised``."""
    assert record.name == name and isinstance(record.success, bool)
    assert record.reason in REASONS and record.success == (record.reason == "")
    if record.reason == "error":
        assert "\n" not in record.error and record.error.startswith(raised), record.error
    json.dumps(record_dict(record), allow_nan=False)


# --- flights whose ball jumps ----------------------------------------------------------


@st.composite
def hostile_flights(draw):
    """A recorded flight of the base throw's, resampled, its ball jumping, teleported,
    shaken or moved far, every position within 100 m of the origin (the reader's bound)."""
    stride = draw(st.sampled_from([1, 3, 10]))  # 1 kHz, 333 Hz, 100 Hz
    last = draw(st.integers(12 * stride, len(BASE.t_s) - 1))  # 12 samples or more
    t = BASE.t_s[: last + 1 : stride].copy()
    p = BASE.p_world[: last + 1 : stride].copy()
    kind = draw(st.sampled_from(["every other", "some", "step", "noise", "far", "swap"]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    far = np.array(draw(st.tuples(*[st.floats(-57.0, 57.0)] * 3)))
    if kind == "every other":
        p[draw(st.integers(0, 1)) :: 2] = far
    elif kind == "some":
        rows = rng.random(len(t)) < draw(st.floats(0.01, 0.5))
        p[rows] = far
    elif kind == "step":
        p[draw(st.integers(1, len(t) - 1)) :] += far / 2.0
    elif kind == "noise":
        p += rng.normal(0.0, draw(st.sampled_from([1e-3, 0.05, 1.0])), size=p.shape)
    elif kind == "far":
        p = p * draw(st.floats(-20.0, 20.0))
    else:
        p = p[rng.permutation(len(p))]
    return Throw(t, np.clip(p, -57.0, 57.0), f"hostile-{kind}")


@given(flight=hostile_flights())
def test_a_flight_whose_ball_jumps_is_recorded_and_its_run_ends(flight, tmp_path_factory):
    path = tmp_path_factory.mktemp("flight") / "throw.csv"
    try:
        write_throw(path, flight)
        throw = read_throw(path)
    except ThrowFileError as exc:  # the reader's refusal: its own suite checks it
        assert "\n" not in str(exc)
        return
    run = runner()
    checked = Checked(run.rig.controller, run.rig.robot)
    run.rig = replace(run.rig, controller=checked)
    try:
        finished = run.run(throw)
    finally:
        run.rig = replace(run.rig, controller=checked.controller)
    _assert_recorded(finished.record, throw.name)
    assert checked.wrong == []
    limit = math.ceil((throw.t_s[-1] + 1.5 - throw.t_s[0]) / run.rig.sim.dt_s) + 10
    assert finished.sim_steps <= limit


# --- MuJoCo finding the scene unstable --------------------------------------------------


class Poke:
    """The rig's sensor, which at its ``k``-th reading puts ``value`` in the scene's state
    (``qpos`` or ``qvel`` at ``index``): what a contact that blows up leaves there."""

    def __init__(self, sensor, sim, k: int, field: str, index: int, value: float) -> None:
        self.sensor, self.sim = sensor, sim
        self.k, self.field, self.index, self.value = k, field, index, value

    def reset(self, seed=None) -> None:
        self.sensor.reset(seed=seed)
        self.calls = 0

    def __call__(self, t):
        self.calls += 1
        if self.calls == self.k:
            getattr(self.sim.data, self.field)[self.index] = self.value
        return self.sensor(t)


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")  # the monitor's, on NaN
@given(
    k=st.integers(3, 40),
    field=st.sampled_from(["qpos", "qvel"]),
    part=st.sampled_from(["ball", "arm", "finger"]),
    value=st.sampled_from([math.nan, math.inf, -math.inf, 1e11, -1e30]),
)
def test_an_unstable_scene_is_an_error_not_a_rerun(k, field, part, value):
    rig = runner().rig
    at = rig.sim.index
    index = {
        ("qpos", "ball"): at.ball_qpos,
        ("qvel", "ball"): at.ball_dof,
        ("qpos", "arm"): at.arm_qpos[1],
        ("qvel", "arm"): at.arm_dof[1],
        ("qpos", "finger"): at.finger_qpos[0],
        ("qvel", "finger"): at.finger_dof[0],
    }[field, part]
    poked = replace(rig, sensor=Poke(rig.sensor, rig.sim, k, field, int(index), value))
    trace = []
    with pytest.raises(SimulationError) as raised:
        simulate(poked, BASE, trace=trace)
    message = str(raised.value)
    assert "\n" not in message and repr(BASE.name) in message
    assert "MuJoCo found the simulation unstable" in message and "reset it" in message
    assert len(trace) <= k + 1, "stopped at the reset, not replayed from the start"


def test_a_replay_mujoco_cannot_carry_stops_at_its_reset(monkeypatch):
    """The jumping flight MuJoCo blew up on (its ball at 1e5 m/s meets the hand), past the
    replay's own speed check: the reset is found, the loop does not start over."""
    from catchmap.sim import simulation

    monkeypatch.setattr(simulation, "MAX_BALL_SPEED_MPS", math.inf)
    base = generate_throws(2, seed=4)[1]
    p = base.p_world.copy()
    p[1::2] = 50.0
    trace = []
    with pytest.raises(SimulationError, match=r"unstable by t = 0\.488 s, mjWARN_BADQACC .*ball"):
        simulate(runner().rig, Throw(base.t_s, p, "jumps"), trace=trace, max_steps=5000)
    assert len(trace) == 489


@given(max_steps=st.integers(1, 60))
def test_the_loop_ends_by_its_step_count(max_steps):
    trace = []
    with pytest.raises(SimulationError, match=f"did not end within {max_steps} steps"):
        simulate(runner().rig, BASE, trace=trace, max_steps=max_steps)
    assert len(trace) == max_steps


# --- joint sensors that raise or return garbage -----------------------------------------


class Sensor:
    """A joint state whose fields raise ``error`` when read, or are ``garbage``."""

    def __init__(self, error=None, garbage=None) -> None:
        self.error, self.garbage = error, garbage

    @property
    def q(self):
        if self.error is not None:
            raise self.error
        return self.garbage

    @property
    def qd(self):
        return np.zeros(4) if self.error is None else self.q


class _NoArray:
    def __array__(self, *args, **kwargs):
        raise RuntimeError("driver lost")


class _Odd(Exception):
    pass


ERRORS = st.sampled_from(
    [
        RuntimeError("bus fault"),
        ValueError("bad frame"),
        KeyError("q"),
        IndexError("joint 5"),
        TypeError("not ready"),
        ZeroDivisionError("encoder"),
        OSError(5, "I/O error"),
        TimeoutError("no frame"),
        OverflowError("counter"),
        FloatingPointError("nan"),
        MemoryError(),
        RecursionError("deep"),
        StopIteration(),
        AssertionError("driver check"),
        LookupError("joint"),
        np.linalg.LinAlgError("singular"),
        _Odd("vendor"),
    ]
)
# Joint states that are no measurement, whatever NumPy makes of them.
GARBAGE = st.one_of(
    st.none(),
    st.text(max_size=5),
    st.integers(-(10**400), 10**400),
    st.lists(st.floats(-1.0, 1.0), max_size=6).filter(lambda x: len(x) != 4),
    st.lists(st.floats(), min_size=4, max_size=4).map(lambda x: [*x[:3], math.nan]),
    st.just([1, 2, 3, "four"]),
    st.just({"q": [0, 0, 0, 0]}),
    st.just(_NoArray()),
    st.just(np.array(["a", "b", "c", "d"])),
    st.just(np.zeros((2, 3))),
    st.just(np.array([1e300, 0, 0, 0])),
    st.just(np.array([None] * 4, dtype=object)),
)


@pytest.fixture(scope="module")
def controllers():
    rig = runner().rig
    return {
        name: make_controller(name, rig.robot, rig.controller.learned)
        for name in ("direct", "predictive")
    }


@given(
    name=st.sampled_from(["direct", "predictive"]),
    phase=st.sampled_from(["wait", "hold"]),
    bad=st.one_of(ERRORS.map(lambda e: Sensor(error=e)), GARBAGE.map(lambda g: Sensor(garbage=g))),
    at=st.integers(0, 5),
)
def test_a_joint_sensor_that_raises_or_lies_is_a_fault_never_an_exception(
    controllers, name, phase, bad, at
):
    controller = controllers[name]
    robot = runner().rig.robot
    compiled = controller._compiled
    controller.reset()
    controller.phase = phase  # at rest (the compiled cycle), or waiting for the ball
    good = JointState(Q_READY.copy(), np.zeros(4))
    for k in range(8):
        command = controller.step(k * 1e-3, None, bad if k == at else good)
        assert np.all(np.isfinite(command.tau)) and np.all(np.abs(command.tau) <= robot.tau_max)
        assert np.all(np.isfinite(command.q_fingers))
        if k >= at:
            assert command.phase == "fault" and command.failure
    assert controller._compiled is compiled, "one bad input does not switch the C off"
    controller.reset()
    assert controller.step(0.0, None, good).phase == "wait"


# --- campaign streams with mutated lines ------------------------------------------------

CAMPAIGN = {"seed": 4, "n": 3, "scenario": "paper"}
THROWS = generate_throws(3, seed=4)


@cache
def stream_lines() -> tuple[bytes, ...]:
    """A campaign stream's lines as this version writes them: a throw that ran, one
    unreachable, one that raised."""
    import tempfile
    from pathlib import Path

    ran = runner().run(THROWS[0]).record
    records = [
        ran,
        ThrowRecord.unreachable(THROWS[1].name, 4),
        ThrowRecord.failed(THROWS[2].name, 4, "RuntimeError: boom (at x.py:1)"),
    ]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "s.jsonl"
        stream = RecordStream(path, CAMPAIGN)
        for index, record in enumerate(records):
            stream.append(index, Finished(record, record.sim_steps))
        stream.close()
        return tuple(path.read_bytes().splitlines(keepends=True))


JSON_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**25), 10**25)
    | st.floats()
    | st.text(max_size=8)
    | st.sampled_from(["yes", "", "error", "missed", "seed4-0000"]),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner),
    max_leaves=6,
)
KEYS = st.sampled_from(
    ["index", "name", "success", "reason", "t0_s", "peak_tau_ratio", "sim_steps", "error"]
    + ["catchable", "replay_error_m", "catch_kind", "unknown", "catchmap_eval"]
)


@st.composite
def mutated_streams(draw) -> bytes:
    lines = list(stream_lines())
    kind = draw(st.sampled_from(["set", "drop", "header", "bytes", "again", "cut", "deep"]))
    k = draw(st.integers(0, len(lines) - 1))
    if kind in ("set", "drop", "header"):
        doc = json.loads(lines[k])
        if kind == "header":
            doc = {"catchmap_eval": draw(JSON_VALUES)} if draw(st.booleans()) else draw(JSON_VALUES)
        elif kind == "set":
            doc[draw(KEYS)] = draw(JSON_VALUES)
        else:
            doc.pop(draw(st.sampled_from(sorted(doc))), None)
        lines[k] = (json.dumps(doc) + "\n").encode()  # NaN and Infinity as Python writes them
    elif kind == "bytes":
        line = lines[k]
        at = draw(st.integers(0, len(line) - 1))
        lines[k] = line[:at] + draw(st.binary(min_size=1, max_size=4)) + line[at + 1 :]
    elif kind == "again":
        lines.insert(k, lines[max(k, 1)])
    elif kind == "cut":
        whole = b"".join(lines)
        return whole[: draw(st.integers(0, len(whole)))]
    else:
        depth = draw(st.integers(60, 5000))
        lines[k] = b'{"index": 0, "name": ' + b"[" * depth + b"]" * depth + b"}\n"
    return b"".join(lines)


@given(data=mutated_streams())
def test_a_mutated_stream_is_resumed_only_as_written_or_refused(data, tmp_path_factory):
    path = tmp_path_factory.mktemp("stream") / "s.jsonl"
    path.write_bytes(data)
    try:
        done = RecordStream(path, CAMPAIGN, resume=True).recorded(THROWS)
    except CatchmapError as exc:
        message = str(exc)
        assert "\n" not in message and str(path) in message, message
        return
    lines = data.split(b"\n")[:-1]
    if not data:
        assert done == {}, "an empty file starts the campaign"
        return
    assert json.loads(lines[0]) == {"catchmap_eval": CAMPAIGN}
    for line in lines[1:]:
        doc = json.loads(line)
        record = done[doc.pop("index")].record
        _assert_recorded(record, doc["name"], raised="")
        written = record_dict(record)
        assert all(written.get(key, "") == value for key, value in doc.items()), (doc, written)
