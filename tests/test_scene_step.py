"""The scene's step around mj_step (the core's ``SceneStep``, core/src/scene.cpp) against
the mathematics: the actuators' torque and speed envelope, the free ball's drag, Magnus and
gust forces, a replayed flight's force and the shake, as they land in MuJoCo's data."""

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from catchmap.ball.params import BallParams
from catchmap.ball.scenarios import generate_throws
from catchmap.ball.throw import Throw
from catchmap.sim.simulation import SERVO_SPEED_BAND, Simulation


def _envelope(sim, tau, qd):
    """The actuator's torque, written out: full torque up to 95 % of the speed limit,
    none at it, braking beyond."""
    k = sim.tau_max / (SERVO_SPEED_BAND * sim.qd_max)
    upper = np.clip(k * (sim.qd_max - qd), -sim.tau_max, sim.tau_max)
    lower = np.clip(k * (-sim.qd_max - qd), -sim.tau_max, sim.tau_max)
    return np.clip(tau, lower, upper)


@pytest.mark.parametrize("speed_share", [0.0, 0.5, 0.97, 1.0, 1.3, -1.1])
def test_the_arm_gets_its_torque_within_the_envelope(speed_share):
    sim = Simulation()
    sim.reset()
    qd = speed_share * sim.qd_max * np.array([1.0, -1.0, 1.0, -1.0])
    sim.data.qvel[sim.index.arm_dof] = qd
    tau = np.array([1e4, -1e4, 0.3, -2.0]) * sim.tau_max / 10
    fingers = np.linspace(0.1, 0.6, 6)
    sim.step(tau, fingers)
    np.testing.assert_allclose(
        sim.data.ctrl[sim.index.arm_act], _envelope(sim, tau, qd), rtol=1e-15
    )
    np.testing.assert_array_equal(sim.data.ctrl[sim.index.finger_act], fingers)
    if speed_share >= 1.0:  # at or past the limit nothing drives the joint faster
        assert sim.data.ctrl[sim.index.arm_act][0] <= 0.0


def test_a_nan_torque_is_passed_on_as_numpy_clips_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo may write its warning about the NaN
    sim = Simulation()
    sim.reset()
    sim.step(np.array([math.nan, 1.0, 0.0, 0.0]))
    assert math.isnan(sim.data.ctrl[sim.index.arm_act][0])


def test_the_free_ball_feels_its_drag_magnus_and_gust():
    ball = BallParams(lift_coefficient=0.2, spin=(0.0, 30.0, 150.0))  # this throw's real ball
    throw = dataclasses.replace(generate_throws(1, seed=4, scenario="gust")[0], ball=ball)
    sim = Simulation()
    sim.reset(throw=throw)
    gust = throw.gust
    seen = set()
    for _ in range(int((gust.t_s + gust.duration_s + 0.02 - sim.data.time) / sim.dt_s)):
        t = float(sim.data.time)
        dof = sim.index.ball_dof
        v, w = sim.data.qvel[dof : dof + 3].copy(), sim.data.qvel[dof + 3 : dof + 6].copy()
        sim.step(np.zeros(4))
        if sim.first_contact_s is not None:
            break
        expected = sim._drag_force * np.linalg.norm(v) * v + sim._magnus_force * np.cross(w, v)
        if gust.active(t):
            expected = expected + ball.mass * np.asarray(gust.accel)
            seen.add("gust")
        else:
            seen.add("calm")
        applied = sim.data.xfrc_applied[sim.index.ball_body, :3]
        np.testing.assert_allclose(applied, expected, rtol=1e-12, atol=1e-15)
    assert seen == {"gust", "calm"}


def test_a_replayed_flight_and_a_shake_give_their_forces():
    generated = generate_throws(1, seed=5)[0]
    sim = Simulation()
    sim.reset(throw=Throw(generated.t_s, generated.p_world, "recorded"))
    for _ in range(50):
        sim.step(np.zeros(4))
    k = sim._replay.index(float(sim.data.time) - sim.dt_s)
    gravity = np.array([0.0, 0.0, -sim.ball.gravity])
    applied = sim.data.xfrc_applied[sim.index.ball_body, :3]
    np.testing.assert_array_equal(applied, sim.ball.mass * (sim._replay.a[k] - gravity))
    assert sim.replay_error_m is not None and sim.replay_error_m < 1e-3
    sim.shake_accel = np.array([0.0, 19.6, 0.0])
    sim.step(np.zeros(4))
    k = sim._replay.index(float(sim.data.time) - sim.dt_s)
    shaken = sim.ball.mass * (sim._replay.a[k] - gravity) + sim.ball.mass * sim.shake_accel
    np.testing.assert_array_equal(sim.data.xfrc_applied[sim.index.ball_body, :3], shaken)


def test_a_fatal_error_of_mj_step_is_raised_not_fatal(monkeypatch):
    """mj_step runs through MuJoCo's bindings, which raise its fatal errors (a campaign
    records them as the throw's error)."""
    sim = Simulation()
    sim.reset(throw=generate_throws(1, seed=5)[0])

    def failing(model, data):
        raise mujoco.FatalError("mj_stackAlloc: insufficient memory")

    monkeypatch.setattr(mujoco, "mj_step", failing)
    with pytest.raises(mujoco.FatalError):
        sim.step(np.zeros(4))


def test_the_step_refuses_arrays_it_would_write_past():
    from catchmap import _core

    step = _core.SceneStep([0], [0], [4], 3, 1, [1.0], [1.0], [1.0])  # qvel 7, ctrl 5, 4 bodies
    enough = (np.zeros(7), np.zeros(5), np.zeros((4, 6)))
    step.before(0.0, *enough, np.zeros(1), None, None, None)
    for k, short in enumerate((np.zeros(6), np.zeros(4), np.zeros((3, 6)))):
        arrays = [*enough[:k], short, *enough[k + 1 :]]
        with pytest.raises(ValueError, match="too small"):
            step.before(0.0, *arrays, np.zeros(1), None, None, None)
    for arm_act, ball_body, ball_dof in (([-1], 0, 0), ([0], -1, 0), ([0], 0, -3)):
        with pytest.raises(ValueError, match="index below 0"):
            _core.SceneStep(arm_act, [0], [], ball_body, ball_dof, [1.0], [1.0], [1.0])


def test_a_new_simulation_has_its_ball_s_drag_before_any_reset():
    sim = Simulation()
    dof = sim.index.ball_dof
    sim.data.qvel[dof : dof + 3] = (5.0, 0.0, 0.0)
    sim.step(np.zeros(4))
    expected = sim._drag_force * 5.0 * np.array([5.0, 0.0, 0.0])
    np.testing.assert_allclose(sim.data.xfrc_applied[sim.index.ball_body, :3], expected)
