"""The compiled simulation step (sim/step.c) against the Python step it replaces: the same
world bit for bit, step by step, for every kind of flight it flies."""

import dataclasses
import math

import numpy as np
import pytest

from catchmap.ball.scenarios import generate_throws
from catchmap.ball.throw import Throw
from catchmap.evaluation.episode import build_rig, run_throw
from catchmap.evaluation.record import Log
from catchmap.sim import native
from catchmap.sim.simulation import Simulation

pytestmark = pytest.mark.skipif(
    native.library() is None or native.numpy_ddot() is None, reason="no compiled step"
)


def _rigs():
    compiled, python = build_rig(), build_rig()
    python.sim._native = None
    assert compiled.sim._native is not None
    return compiled, python


# paper: drag alone; spin: Magnus; gust: a gust's force for a while; deflect: the velocity
# turned mid-flight (in Python before the compiled step); lob and stray: other contacts.
@pytest.mark.parametrize("family", ["paper", "spin", "gust", "deflect", "lob", "stray"])
def test_closed_loop_throws_are_the_python_steps_bit_for_bit(family):
    compiled, python = _rigs()
    for throw in generate_throws(2, seed=17, scenario=family):
        logs = Log(), Log()
        pairs = zip((compiled, python), logs, strict=True)
        records = [repr(dataclasses.asdict(run_throw(throw, rig, log))) for rig, log in pairs]
        assert records[0] == records[1]
        assert np.array_equal(np.array(logs[0].qpos), np.array(logs[1].qpos))
        assert compiled.sim.first_contact_s == python.sim.first_contact_s


@pytest.mark.parametrize("family", ["spin", "gust"])
def test_each_step_leaves_the_same_data_whatever_the_torque(family, tmp_path, monkeypatch):
    """Torques beyond the envelope, NaN, and finger targets given or not: qpos, qvel, ctrl,
    the applied force and the contacts the same after every step (spin: Magnus; gust: its
    force while it blows)."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings about the NaN to MUJOCO_LOG.TXT
    sims = Simulation(), Simulation()
    sims[1]._native = None
    throw = generate_throws(1, seed=5, scenario=family)[0]
    for sim in sims:
        sim.reset(throw=throw)
    rng = np.random.default_rng(2)
    for k in range(600):
        tau = rng.normal(scale=400.0, size=4)
        if k % 97 == 3:
            tau[k % 4] = math.nan
        fingers = rng.uniform(0.0, 1.5, size=6) if k % 3 else None
        for sim in sims:
            sim.step(tau, fingers)
        a, b = (sim.data for sim in sims)
        for field in ("qpos", "qvel", "ctrl", "xfrc_applied", "time"):
            assert np.array_equal(getattr(a, field), getattr(b, field), equal_nan=True), field
        assert sims[0].step_contacts == sims[1].step_contacts


def _contacts_per_step(rig, throw) -> list:
    """The ball's contacts after every step of a closed-loop throw."""
    seen, step = [], rig.sim.step

    def recorded(*args):
        step(*args)
        seen.append(list(rig.sim.step_contacts))

    rig.sim.step = recorded
    run_throw(throw, rig)
    return seen


@pytest.mark.parametrize("buffer", [None, 0])
def test_the_contacts_are_the_python_scans_step_by_step(buffer):
    """Caught throws (the ball in the hand for hundreds of steps): the same geoms in the same
    order after every step; also where they overflow the compiled buffer (then scanned in
    Python)."""
    compiled, python = _rigs()
    if buffer is not None:
        sim = compiled.sim
        sim._native = native.NativeStep(sim, native.library(), native.numpy_ddot(), buffer)
    for throw in generate_throws(2, seed=17, scenario="lob"):
        mine, theirs = _contacts_per_step(compiled, throw), _contacts_per_step(python, throw)
        assert mine == theirs
        assert sum(map(bool, mine)) > 100


def test_a_fatal_error_of_mj_step_is_raised_not_fatal(monkeypatch):
    """mj_step runs through MuJoCo's bindings, which raise its fatal errors (a campaign
    records them as the throw's error); from C, MuJoCo would end the process."""
    import mujoco

    sim = Simulation()
    sim.reset(throw=generate_throws(1, seed=5)[0])

    def failing(model, data):
        raise mujoco.FatalError("mj_stackAlloc: insufficient memory")

    monkeypatch.setattr(mujoco, "mj_step", failing)
    with pytest.raises(mujoco.FatalError):
        sim.step(np.zeros(4))


def test_a_replayed_flight_steps_in_python():
    """A recorded flight is put back on its samples every step: that stays in Python, and
    the compiled step is not called for it."""
    sim = Simulation()
    calls = []
    step = sim._native.step
    sim._native.step = lambda *args: calls.append(1) or step(*args)
    generated = generate_throws(1, seed=5)[0]
    sim.reset(throw=Throw(generated.t_s, generated.p_world, "recorded"))
    for _ in range(50):
        sim.step(np.zeros(4))
    assert not calls and sim.replay_error_m is not None


def test_the_compiled_step_refuses_to_be_copied():
    with pytest.raises(TypeError, match="C pointers"):
        import pickle

        pickle.dumps(Simulation()._native)
