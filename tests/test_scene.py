"""The MuJoCo scene: compiled from the URDF, it agrees with Pinocchio and steps cleanly."""

import mujoco
import numpy as np
import pytest

from catchmap.arm.profiles import PROFILES
from catchmap.arm.robot import HAND_OPEN, Robot
from catchmap.ball.scenarios import generate_throws
from catchmap.sim.scene import VISION_CAMERAS, SceneIndex, build_model, build_spec
from catchmap.sim.simulation import Simulation


@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_pinocchio_and_mujoco_agree(profile):
    """Catch point and inverse dynamics at 100 seeded random states, constraints off."""
    model = build_model(profile)
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    data = mujoco.MjData(model)
    index = SceneIndex(model)
    robot = Robot(profile)
    rng = np.random.default_rng(7)
    for _ in range(100):
        q = rng.uniform(robot.q_min, robot.q_max)
        qd, qdd = rng.uniform(-10, 10, 4), rng.uniform(-50, 50, 4)
        mujoco.mj_resetData(model, data)
        data.qpos[index.finger_qpos] = HAND_OPEN  # the pose Robot locks the fingers in
        data.qpos[index.arm_qpos], data.qvel[index.arm_dof] = q, qd
        data.qacc[index.arm_dof] = qdd
        mujoco.mj_inverse(model, data)
        np.testing.assert_allclose(data.xpos[index.catch_body], robot.catch_position(q), atol=1e-8)
        np.testing.assert_allclose(
            data.qfrc_inverse[index.arm_dof], robot.inverse_dynamics(q, qd, qdd), atol=1e-8
        )


def _step_under_small_torques(model, seed):
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("ready").id)
    index = SceneIndex(model)
    rng = np.random.default_rng(seed)
    for _ in range(round(1.0 / model.opt.timestep)):
        data.ctrl[index.arm_act] = rng.normal(0.0, 2.0, 4)
        data.ctrl[index.finger_act] = rng.uniform(0.0, 1.5, 6)
        mujoco.mj_step(model, data)
    return data


@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_every_scene_compiles_and_steps_without_warning(profile, tmp_path):
    spec = build_spec(profile)
    # The scene as a user would get it from `catchmap scene`: its XML compiles to the same.
    xml = tmp_path / "scene.xml"
    xml.write_text(spec.to_xml())
    for model in (spec.compile(), mujoco.MjModel.from_xml_path(str(xml))):
        assert model.opt.timestep <= 1e-3
        data = _step_under_small_torques(model, 0)
        assert all(w.number == 0 for w in data.warning), "MuJoCo raised a warning"
        assert np.all(np.isfinite(data.qpos))


def test_scene_has_what_catching_needs():
    model = build_model()
    names = {model.camera(i).name for i in range(model.ncam)}
    assert {c.name for c in VISION_CAMERAS} <= names
    assert model.geom("ball").size[0] == pytest.approx(0.04)
    assert model.body("ball").mass[0] == pytest.approx(0.06)
    assert model.body("base_link").pos[2] == pytest.approx(0.5)
    # Arm torques are limited by the profile, not by the URDF's placeholder efforts.
    index = SceneIndex(model)
    np.testing.assert_allclose(
        model.actuator_ctrlrange[index.arm_act, 1], PROFILES["highspeed"].tau_max
    )
    assert not model.jnt_actfrclimited[:4].any()
    # The ball's centre of mass is its centre (MjSpec needs ipos set explicitly).
    np.testing.assert_array_equal(model.body("ball").ipos, 0.0)


def test_dropped_ball_lands_below_its_release():
    """A ball dropped from rest falls straight down and comes to rest on the floor."""
    sim = Simulation()
    sim.reset()
    adr = sim.index.ball_qpos
    sim.data.qpos[adr : adr + 3] = (2.0, 1.0, 1.0)
    for _ in range(2000):
        sim.step(np.zeros(4))
    np.testing.assert_allclose(sim.ball_position(), (2.0, 1.0, 0.04), atol=2e-3)
    assert sim.ball_in_contact()
    assert sim.warnings() == {}


def test_simulated_flight_follows_the_flight_model():
    """MuJoCo's ball, with drag applied as a force, stays on the flight model's path."""
    from catchmap.ball.scenarios import generate_throws

    throw = generate_throws(1, seed=3)[0]
    sim = Simulation()
    sim.reset(throw=throw)
    gaps = []
    for k in range(1, 200):
        sim.step(np.zeros(4))
        gaps.append(np.linalg.norm(sim.ball_position() - throw.p_world[k]))
    # MuJoCo integrates the free ball at first order in the 1 ms step: ~1 mm per 0.2 s.
    assert max(gaps) < 3e-3


def test_hand_geoms_are_the_hand_bodies_geoms():
    model = build_model()
    index = SceneIndex(model)
    expected = {g for g in range(model.ngeom) if model.geom_bodyid[g] in index.hand_bodies}
    assert index.hand_geoms == expected and len(expected) >= 7
    assert not {index.ball_geom, index.floor_geom} & index.hand_geoms


def test_a_copied_simulation_reads_its_own_state():
    """The arm's state comes from views into the data: a copy takes them from its own."""
    import copy
    import pickle

    sim = Simulation()
    sim.reset(throw=generate_throws(1, seed=3, scenario="gust")[0])
    for other in (copy.deepcopy(sim), pickle.loads(pickle.dumps(sim))):
        for _ in range(50):
            other.step(np.array([20.0, -30.0, 5.0, 10.0]))
        q, qd = other.arm_state()
        assert np.array_equal(q, other.data.qpos[other.index.arm_qpos])
        assert np.array_equal(qd, other.data.qvel[other.index.arm_dof])
        assert not np.array_equal(q, sim.arm_state()[0])
        # Its step writes into its own data, with the same throw's forces.
        assert np.shares_memory(other._arrays[2], other.data.xfrc_applied)
        assert not np.shares_memory(other._arrays[2], sim.data.xfrc_applied)
    sim.step(np.zeros(4))
    twin = copy.deepcopy(sim)
    for s in (sim, twin):
        for _ in range(300):  # into the gust
            s.step(np.zeros(4))
    assert np.array_equal(twin.data.xfrc_applied, sim.data.xfrc_applied)
    assert np.array_equal(twin.data.qpos, sim.data.qpos)


def test_a_copied_monitor_reads_its_own_simulation():
    import copy

    from catchmap.evaluation.monitor import Monitor

    sim = Simulation()
    sim.reset()
    monitor = Monitor(sim, Robot(), estimate_errors=False)
    other = copy.deepcopy(monitor)
    assert np.shares_memory(other._ball_p, other.sim.data.qpos)
    assert not np.shares_memory(other._ball_p, sim.data.qpos)
    assert other.cage._views is None or other.cage._views[0] is other.sim.data
