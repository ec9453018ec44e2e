"""The arm: kinematics of the catch point, dynamics and limits, from Pinocchio.

The model is the URDF in ``catchmap/arm/models`` (the one source of truth for the arm's
numbers; the MuJoCo scene is compiled from the same file). The hand's finger joints are
locked at their open pose, so :class:`Robot` is the 4-DOF arm carrying a rigid hand.
"""

from __future__ import annotations

import hashlib
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from catchmap import linalg
from catchmap.arm.profiles import DEFAULT_PROFILE, get_profile

URDF_PATH = Path(str(resources.files("catchmap.arm") / "models" / "wam4.urdf"))

# The arm's base plate stands on a 0.5 m pedestal (DESIGN §2): J1 at 0.846 m.
PEDESTAL_HEIGHT_M = 0.5
ARM_JOINTS = ("j1", "j2", "j3", "j4")
FINGER_JOINTS = ("f1_prox", "f1_dist", "f2_prox", "f2_dist", "f3_prox", "f3_dist")
CATCH_FRAME = "catch"
# Barrett's home pose, folded against the joint limits [rad].
Q_HOME = np.array([0.0, -1.96, 0.0, 3.1])
# The hand's open pose while the arm moves to a catch: each finger's proximal joint lifted
# 1 rad, distal straight, a cup the ball enters along the palm normal [rad].
HAND_OPEN = (1.0, 0.0) * 3
# The hand's links (the URDF's): the palm and the three two-link fingers.
HAND_LINKS = ("palm", *(f"f{k}_{part}" for k in (1, 2, 3) for part in ("proximal", "distal")))
# Waiting pose before a throw: hand raised in front of the shoulder, elbow bent [rad].
Q_READY = np.array([0.0, 0.4, 0.0, 2.0])


def model_hash(urdf_path: Path = URDF_PATH) -> str:
    """SHA-256 of the URDF's bytes, to tie learned files to the arm they were made for."""
    return hashlib.sha256(Path(urdf_path).read_bytes()).hexdigest()


def build_full_model(urdf_path: Path = URDF_PATH) -> pin.Model:
    """The arm and hand with every joint (arm and fingers), base on the pedestal."""
    model = pin.buildModelFromUrdf(str(urdf_path))
    lift = pin.SE3(np.eye(3), np.array([0.0, 0.0, PEDESTAL_HEIGHT_M]))
    j1 = model.getJointId(ARM_JOINTS[0])
    model.jointPlacements[j1] = lift * model.jointPlacements[j1]
    for frame in model.frames:
        if frame.parentJoint == 0 and frame.name != "universe":
            frame.placement = lift * frame.placement
    return model


class Robot:
    """The 4-DOF arm with its hand locked in a pose, in the world frame (DESIGN §3).

    Args:
        profile: name of the limit profile (``highspeed`` or ``stock``).
        urdf_path: the arm's URDF.
        q_fingers: the finger joint angles the hand is locked at in [rad], shape (6,);
            default the open hand, as it is while the arm moves.
    """

    def __init__(
        self,
        profile: str = DEFAULT_PROFILE,
        urdf_path: Path = URDF_PATH,
        q_fingers: np.ndarray | None = None,
    ) -> None:
        self.profile = get_profile(profile)
        self.urdf_path = Path(urdf_path)
        full = build_full_model(self.urdf_path)
        q_ref = pin.neutral(full)
        q_fingers = HAND_OPEN if q_fingers is None else q_fingers
        for name, value in zip(FINGER_JOINTS, q_fingers, strict=True):
            q_ref[full.joints[full.getJointId(name)].idx_q] = value
        lock = [full.getJointId(name) for name in FINGER_JOINTS]
        self.model = pin.buildReducedModel(full, lock, q_ref)
        self.model.armature[:] = self.profile.armature
        self.data = self.model.createData()
        self.catch_frame = self.model.getFrameId(CATCH_FRAME)
        self.nq = self.model.nq
        self._lower = np.tril_indices(self.nq, -1)
        self.q_min = self.model.lowerPositionLimit.copy()
        self.q_max = self.model.upperPositionLimit.copy()
        self.qd_max = np.array(self.profile.qd_max)
        self.tau_max = np.array(self.profile.tau_max)
        for array in (self.q_min, self.q_max, self.qd_max, self.tau_max):
            array.flags.writeable = False

    def shoulder_position(self) -> np.ndarray:
        """Where the shoulder's axes (J1, J2) meet, in the world frame [m], shape (3,)."""
        pin.forwardKinematics(self.model, self.data, pin.neutral(self.model))
        return self.data.oMi[self.model.getJointId(ARM_JOINTS[1])].translation.copy()

    def catch_position(self, q: np.ndarray) -> np.ndarray:
        """Catch point l(q) in the world frame in [m], shape (3,)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.catch_frame].translation.copy()

    def catch_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The catch frame in the world: its origin l(q) [m], shape (3,), and its axes,
        shape (3, 3), the third along the palm's normal (out of the palm)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        frame = self.data.oMf[self.catch_frame]
        return frame.translation.copy(), frame.rotation.copy()

    def catch_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Linear Jacobian ∂l/∂q of the catch point in the world frame [m/rad], shape (3, nq)."""
        J = pin.computeFrameJacobian(
            self.model, self.data, q, self.catch_frame, pin.LOCAL_WORLD_ALIGNED
        )
        return J[:3].copy()

    def catch_jdot_qdot(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """J̇(q, q̇) q̇ of the catch point: its acceleration at q̈ = 0 in [m/s²], shape (3,)."""
        pin.forwardKinematics(self.model, self.data, q, qd, np.zeros(self.nq))
        acc = pin.getFrameClassicalAcceleration(
            self.model, self.data, self.catch_frame, pin.LOCAL_WORLD_ALIGNED
        )
        return acc.linear.copy()

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Joint torque M(q) q̈ + C(q, q̇) q̇ + g(q) (eq. 12, armature included) [N m], (nq,)."""
        return pin.rnea(self.model, self.data, q, qd, qdd).copy()

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia M(q), armature included, in [kg m²], shape (nq, nq)."""
        # np.triu(M) + np.triu(M, 1).T, crba's upper triangle mirrored, without triu's
        # masks (15 -> 4 us): each entry plus 0.0, as those sums give it (-0.0 is +0.0).
        M = pin.crba(self.model, self.data, q) + 0.0
        M[self._lower] = M.T[self._lower]
        return M

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque g(q) in [N m], shape (nq,)."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def within_joint_limits(self, q: np.ndarray) -> bool:
        """Whether q lies inside the URDF's joint position limits (False where q holds NaN)."""
        if type(q) is np.ndarray and q.shape == self.q_min.shape:
            # The same comparisons on floats, without two array reductions.
            bounds = zip(q.tolist(), self.q_min.tolist(), self.q_max.tolist(), strict=True)
            return all(low <= x <= high for x, low, high in bounds)
        return bool(np.all(q >= self.q_min) and np.all(q <= self.q_max))

    def solve_catch_point(
        self, p_world: np.ndarray, q_warm: np.ndarray, joints, iterations: int
    ) -> np.ndarray:
        """Inverse kinematics of the catch point: ``iterations`` Newton steps on ``joints``
        (three indexes, a list or an array) from ``q_warm``, the others held. Returns q
        [rad], shape (nq,).

        :func:`catchmap.arm.newton.newton`'s steps with a tolerance of 0, the residual read
        from the frame placement that the Jacobian's forward kinematics leaves in
        ``data.oMf`` (the one :meth:`catch_position` computes, bit for bit: tests)."""
        q = np.array(q_warm, dtype=float)
        model, data, frame = self.model, self.data, self.catch_frame
        columns = np.asarray(joints, dtype=np.intp)  # indexes as the list does, faster
        position = data.oMf[frame].translation  # a view: each Jacobian's kinematics update it
        x = q[columns]
        for _ in range(iterations):
            q[columns] = x
            J = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)
            err = position - p_world
            if linalg.norm(err) <= 0.0:
                break
            x = x - linalg.solve(J[:3].take(columns, axis=1), err)
        q[columns] = x
        return q
