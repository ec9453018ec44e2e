"""The arm model: the URDF against the published DH chain, derivatives, dynamics, profiles."""

import numpy as np
import pinocchio as pin
import pytest

from catchmap.arm.profiles import PROFILES, get_profile
from catchmap.arm.robot import PEDESTAL_HEIGHT_M, Robot, build_full_model
from catchmap.errors import InvalidParameter

# DESIGN §5: standard DH (a, alpha, d) per joint, no theta offsets; tool d = 0.35.
DH = [
    (0.0, -np.pi / 2, 0.0),
    (0.0, np.pi / 2, 0.0),
    (0.045, -np.pi / 2, 0.55),
    (-0.045, np.pi / 2, 0.0),
]
J1_HEIGHT = 0.346
TOOL_D = 0.35
CATCH_OFFSET = 0.06  # palm 0.02 m + ball radius 0.04 m beyond the tool plate


def dh_tool_pose(q):
    """Tool plate pose by an independent standard-DH product (Spong)."""

    def transform(theta, d, a, alpha):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        return np.array(
            [
                [ct, -st * ca, st * sa, a * ct],
                [st, ct * ca, -ct * sa, a * st],
                [0, sa, ca, d],
                [0, 0, 0, 1.0],
            ]
        )

    T = np.eye(4)
    T[2, 3] = PEDESTAL_HEIGHT_M + J1_HEIGHT
    for qi, (a, alpha, d) in zip(q, DH, strict=True):
        T = T @ transform(qi, d, a, alpha)
    return T @ transform(0.0, TOOL_D, 0.0, 0.0)


@pytest.fixture(scope="module")
def robot():
    return Robot()


def random_states(n, seed, robot):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (
            rng.uniform(robot.q_min, robot.q_max),
            rng.uniform(-10, 10, 4),
            rng.uniform(-50, 50, 4),
        )


def test_tool_plate_is_090_m_above_j1_at_zero():
    model = build_full_model()
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    tool = data.oMf[model.getFrameId("tool")].translation
    j1 = data.oMi[model.getJointId("j1")].translation
    np.testing.assert_allclose(tool - j1, [0.0, 0.0, 0.90], atol=1e-12)
    np.testing.assert_allclose(j1, [0.0, 0.0, PEDESTAL_HEIGHT_M + J1_HEIGHT], atol=1e-12)


def test_urdf_reproduces_dh_chain_at_random_poses(robot):
    model = robot.model
    data = model.createData()
    tool = model.getFrameId("tool")
    for q, _, _ in random_states(200, 1, robot):
        pin.framesForwardKinematics(model, data, q)
        T = dh_tool_pose(q)
        np.testing.assert_allclose(data.oMf[tool].translation, T[:3, 3], atol=1e-12)
        np.testing.assert_allclose(data.oMf[tool].rotation, T[:3, :3], atol=1e-12)
        # The catch point lies on the tool axis, beyond the plate.
        np.testing.assert_allclose(
            robot.catch_position(q), T[:3, 3] + CATCH_OFFSET * T[:3, 2], atol=1e-12
        )


def test_joint_limits_are_the_published_ones(robot):
    np.testing.assert_allclose(robot.q_min, [-2.6, -2.0, -2.8, -0.9])
    np.testing.assert_allclose(robot.q_max, [2.6, 2.0, 2.8, 3.1])


def test_catch_jacobian_matches_finite_differences(robot):
    eps = 1e-6
    for q, _, _ in random_states(20, 2, robot):
        J = robot.catch_jacobian(q)
        J_fd = np.column_stack(
            [
                (robot.catch_position(q + eps * e) - robot.catch_position(q - eps * e)) / (2 * eps)
                for e in np.eye(4)
            ]
        )
        np.testing.assert_allclose(J, J_fd, rtol=1e-6, atol=1e-9)


def test_jdot_qdot_matches_finite_differences(robot):
    eps = 1e-6
    for q, qd, _ in random_states(20, 3, robot):
        J_dot_fd = (robot.catch_jacobian(q + eps * qd) - robot.catch_jacobian(q - eps * qd)) / (
            2 * eps
        )
        np.testing.assert_allclose(
            robot.catch_jdot_qdot(q, qd), J_dot_fd @ qd, rtol=1e-6, atol=1e-7
        )


def test_dynamics_are_consistent(robot):
    for q, qd, qdd in random_states(20, 4, robot):
        M = robot.mass_matrix(q)
        np.testing.assert_array_equal(M, M.T)
        assert np.all(np.linalg.eigvalsh(M) > 0)
        bias = robot.inverse_dynamics(q, qd, np.zeros(4))
        np.testing.assert_allclose(
            robot.inverse_dynamics(q, qd, qdd), M @ qdd + bias, rtol=1e-10, atol=1e-9
        )
        np.testing.assert_allclose(
            robot.gravity(q), robot.inverse_dynamics(q, 0 * qd, 0 * qd), atol=1e-10
        )


def test_armature_comes_from_the_profile():
    q = np.array([0.1, 0.5, -0.2, 1.5])
    for name, profile in PROFILES.items():
        robot = Robot(name)
        M = robot.mass_matrix(q)
        robot.model.armature[:] = 0.0
        np.testing.assert_allclose(M - robot.mass_matrix(q), np.diag(profile.armature), atol=1e-12)


def test_hand_mass_is_carried(robot):
    # The hand (palm and locked fingers) adds 0.8 kg to the arm's 17.51 kg of links.
    assert sum(inertia.mass for inertia in robot.model.inertias) == pytest.approx(
        10.7677 + 3.8749 + 1.8023 + 1.0651 + 0.8, abs=1e-9
    )


def test_profiles_by_name():
    assert get_profile("stock").qd_max == (2.4, 3.5, 6.0, 5.6)
    with pytest.raises(InvalidParameter, match="choose one of: highspeed, stock"):
        get_profile("turbo")
    with pytest.raises(InvalidParameter):
        Robot("turbo")


def test_limits_are_read_only(robot):
    with pytest.raises(ValueError):
        robot.tau_max[0] = 1e6


def test_within_joint_limits_as_the_array_comparison(robot):
    rng = np.random.default_rng(3)
    span = robot.q_max - robot.q_min
    poses = [robot.q_min + span * rng.uniform(-0.2, 1.2, robot.nq) for _ in range(300)]
    poses += [robot.q_min.copy(), robot.q_max.copy(), np.full(robot.nq, np.nan)]
    for q in poses:
        expected = bool(np.all(q >= robot.q_min) and np.all(q <= robot.q_max))
        assert robot.within_joint_limits(q) is expected
        assert robot.within_joint_limits(q.tolist()) is expected
    assert any(robot.within_joint_limits(q) for q in poses)
    assert not all(robot.within_joint_limits(q) for q in poses)


def test_catch_point_ik_is_newtons_method_on_catch_position(robot):
    """solve_catch_point reads its residual from the Jacobian's forward kinematics: the same
    q, bit for bit, as catchmap.arm.newton on catch_position and catch_jacobian (tolerance
    0), from near and far starts, over 0 to 8 steps and two sets of joints."""
    from catchmap.arm.newton import newton

    def by_newton(p_world, q_warm, joints, iterations):
        q = np.array(q_warm, dtype=float)

        def residual(x):
            q[joints] = x
            return robot.catch_position(q) - p_world

        def jacobian(x):
            q[joints] = x
            return robot.catch_jacobian(q)[:, joints]

        q[joints] = newton(residual, jacobian, q[joints], 0.0, iterations)[0]
        return q

    rng = np.random.default_rng(3)
    for k in range(3000):
        q = rng.uniform(robot.q_min, robot.q_max)
        p = robot.catch_position(q + rng.normal(scale=[0.3, 0.01, 0.1][k % 3], size=4))
        joints, iterations = [[0, 1, 3], [0, 1, 2]][k % 2], [3, 8, 1, 0][k % 4]
        outcomes = []
        for solve in (by_newton, robot.solve_catch_point):
            try:
                outcomes.append(solve(p, q, joints, iterations).tobytes())
            except np.linalg.LinAlgError as exc:  # a singular step (J3 off the line)
                outcomes.append(str(exc))
        assert outcomes[0] == outcomes[1], k


def test_the_mass_matrix_is_crbas_upper_triangle_mirrored(robot):
    """M(q) as np.triu(M) + np.triu(M, 1).T of crba's result gives it, bit for bit (signed
    zeros and NaN too), at random poses, at zero and with NaN."""
    rng = np.random.default_rng(8)
    for k in range(3000):
        q = rng.uniform(-7.0, 7.0, size=4)
        if k % 50 == 0:
            q[k % 4] = np.nan
        if k % 77 == 0:
            q[:] = 0.0
        upper = pin.crba(robot.model, robot.data, q)
        expected = np.triu(upper) + np.triu(upper, 1).T
        assert robot.mass_matrix(q).tobytes() == expected.tobytes(), k
