"""``l_c`` of eq. 6: the catch point with the elbow linearized about the catching angle, and its
derivatives, from Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from catchmap.arm.robot import Robot
from catchmap.errors import InvalidParameter
from catchmap.mapping.spec import MappingSpec


class LinearizedKinematics:
    """``l_c`` (eq. 6) and its derivatives, from Pinocchio.

    With the elbow locked at q_alpha, ``l(q̃)`` is a point ``c`` fixed in the frame of the
    elbow's parent link, and ``∂l/∂q_i`` is ``axis × (c − o)`` about the elbow axis: so
    ``l_c`` is the point ``c + s (axis × (c − o))`` of that link, moving in it linearly with
    ``s = q_i − q_alpha``. Its Jacobian and ``J̇_c q̇_c`` are those of a point of the locked
    arm, plus the terms of its motion in the link.
    """

    def __init__(self, robot: Robot, spec: MappingSpec) -> None:
        self.robot, self.spec = robot, spec
        model = robot.model
        elbow_joint = spec.elbow + 1  # Pinocchio joint ids start after the universe
        q_ref = np.array(spec.q_nominal, dtype=float)
        q_ref[spec.elbow] = spec.q_alpha
        self.model = pin.buildReducedModel(model, [elbow_joint], q_ref)
        self.data = self.model.createData()
        self.frame = self.model.getFrameId(model.frames[robot.catch_frame].name)
        placement = self.model.frames[self.frame].placement
        self._rotation = placement.rotation.copy()
        self.c = placement.translation.copy()
        if self.model.frames[self.frame].parentJoint != model.parents[elbow_joint]:
            raise InvalidParameter("the catch point must hang from the elbow's link")
        elbow_in_parent = model.jointPlacements[elbow_joint]
        axis = elbow_in_parent.rotation[:, 2]
        self.w = np.cross(axis, self.c - elbow_in_parent.translation)
        # Joints of the locked model: every joint but the elbow, in order.
        self.kept = [j for j in range(spec.m) if j != spec.elbow]
        self.slots = [self.kept.index(j) if j != spec.elbow else None for j in spec.mapped]

    def _locked_q(self, q_mapped: np.ndarray) -> tuple[np.ndarray, float]:
        q = np.array(self.spec.q_nominal, dtype=float)
        q[list(self.spec.mapped)] = q_mapped
        return q[self.kept], float(q[self.spec.elbow] - self.spec.q_alpha)

    def _place_point(self, s: float) -> None:
        self.model.frames[self.frame].placement = pin.SE3(self._rotation, self.c + s * self.w)

    def position(self, q_mapped: np.ndarray) -> np.ndarray:
        """l_c(q) in the world frame [m], shape (3,)."""
        q, s = self._locked_q(q_mapped)
        self._place_point(s)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.frame].translation.copy()

    def jacobian(self, q_mapped: np.ndarray) -> np.ndarray:
        """J_c = ∂l_c/∂q over the mapped joints [m/rad], shape (3, 3)."""
        q, s = self._locked_q(q_mapped)
        self._place_point(s)
        J = pin.computeFrameJacobian(self.model, self.data, q, self.frame, pin.LOCAL_WORLD_ALIGNED)
        R_link = self.data.oMf[self.frame].rotation @ self._rotation.T
        cols = [J[:3, slot] if slot is not None else R_link @ self.w for slot in self.slots]
        return np.column_stack(cols)

    def jdot_qdot(self, q_mapped: np.ndarray, qd_mapped: np.ndarray) -> np.ndarray:
        """J̇_c q̇_c: acceleration of l_c at q̈ = 0 [m/s²], shape (3,)."""
        q, s = self._locked_q(q_mapped)
        v = np.zeros(self.model.nv)
        s_dot = 0.0
        for j, slot, rate in zip(self.spec.mapped, self.slots, qd_mapped, strict=True):
            if j == self.spec.elbow:
                s_dot = float(rate)
            else:
                v[slot] = rate
        self._place_point(s)
        pin.forwardKinematics(self.model, self.data, q, v, np.zeros(self.model.nv))
        pin.updateFramePlacements(self.model, self.data)
        a_point = pin.getFrameClassicalAcceleration(
            self.model, self.data, self.frame, pin.LOCAL_WORLD_ALIGNED
        ).linear
        omega = pin.getFrameVelocity(
            self.model, self.data, self.frame, pin.LOCAL_WORLD_ALIGNED
        ).angular
        R_link = self.data.oMf[self.frame].rotation @ self._rotation.T
        # A point moving in a rotating link: Coriolis 2 ω × (R ẋ) with ẋ = ṡ w, ẍ = 0.
        return a_point + 2.0 * np.cross(omega, R_link @ self.w) * s_dot


class NearSideInverse:
    """``l_c⁻¹`` in closed form, on the near side, where the arm's geometry allows it.

    With the first two mapped joints' axes crossing at the shoulder ``o`` (perpendicular,
    the first one the base's), and the unmapped joints at their nominal values,
    ``l_c(q) = o + R₁(q₁) R₂(q₂) (p₀ + s w₀)`` with ``p₀, w₀`` fixed and orthogonal to the
    second axis. Rotations keep lengths, so ``|p₀ + s w₀| = |r − o|``: a quadratic in ``s``.
    Its smaller root is the near side, where the catch point comes towards the shoulder as
    ``s`` rises to 0 (the larger one folds the forearm back past its closest approach);
    then ``q₁`` turns the arm's plane to the ball (the hand in front, not reaching over
    the top) and ``q₂`` tilts ``p₀ + s w₀`` onto ``r − o`` in it. No continuation, no
    branch to lose.

    ``available`` is False where the geometry is not of that form; the mapping then
    continues from the catching surface instead.
    """

    def __init__(self, kin: LinearizedKinematics) -> None:
        spec, model = kin.spec, kin.robot.model
        first, second = (j for j in spec.mapped if j != spec.elbow)
        data = model.createData()
        q = np.array(spec.q_nominal, dtype=float)
        q[list(spec.mapped)] = 0.0
        q[spec.elbow] = spec.q_alpha
        pin.forwardKinematics(model, data, q)
        self.o = data.oMi[first + 1].translation.copy()
        self.a1 = data.oMi[first + 1].rotation[:, 2].copy()
        self.a2 = data.oMi[second + 1].rotation[:, 2].copy()
        slot = spec.elbow_slot
        at = np.zeros(3)
        at[slot] = spec.q_alpha
        self.p0 = kin.position(at) - self.o
        at[slot] += 1.0
        self.w0 = kin.position(at) - self.o - self.p0
        self.slots = (list(spec.mapped).index(first), list(spec.mapped).index(second), slot)
        self.q_alpha = spec.q_alpha
        # The arm's plane at q1 = 0: x along the horizontal reach, y across, z the base axis;
        # a rotation by q2 about a2 turns (x, z) from z towards x (sense +1) or away.
        self._ex = np.cross(self.a2, self.a1)
        self._ey = np.cross(self.a1, self._ex)
        self._sense = float(np.sign(self._ey @ self.a2) or 1.0)
        crossing = np.linalg.norm(data.oMi[second + 1].translation - self.o) < 1e-9
        self.available = bool(
            crossing
            and abs(self.a1 @ self.a2) < 1e-9
            and np.allclose(self.a1, [0.0, 0.0, 1.0])
            and abs(self.p0 @ self.a2) < 1e-9
            and abs(self.w0 @ self.a2) < 1e-9
            and first < second < spec.elbow
        )

    def roots(self, r: np.ndarray) -> tuple[float, float] | None:
        """Both roots in s of ``|p₀ + s w₀| = |r − o|``, (near, far); None if there are none."""
        d = np.asarray(r, dtype=float) - self.o
        a, b = self.w0 @ self.w0, 2.0 * self.p0 @ self.w0
        c = self.p0 @ self.p0 - d @ d
        disc = b * b - 4.0 * a * c
        if not disc >= 0.0:
            return None
        root = np.sqrt(disc)
        return (-b - root) / (2.0 * a), (-b + root) / (2.0 * a)

    def __call__(self, r: np.ndarray) -> np.ndarray | None:
        """q_c over the mapped joints on the near side [rad], shape (3,); None where r lies
        closer to the shoulder than the catch point ever comes."""
        roots = self.roots(r)
        if roots is None:
            return None
        s = roots[0]
        d = np.asarray(r, dtype=float) - self.o
        q1, q2 = self.turn(d, self.p0 + s * self.w0)
        q = np.empty(3)
        q[list(self.slots)] = (float(wrapped(q1)), float(wrapped(q2)), self.q_alpha + s)
        return q

    def turn(self, d: np.ndarray, u: np.ndarray):
        """The first two mapped joints' angles (q₁, q₂) that turn the arm's plane to ``d``
        (a point less the shoulder ``o``) and tilt ``u`` (the catch point at q₁ = q₂ = 0,
        less ``o``) onto it [rad], not wrapped; ``d`` and ``u`` of shape (3,), or (n, 3)
        for n points at once (:class:`catchmap.control.intercept.ElbowReach`)."""
        ex, ey, ez = self._ex, self._ey, self.a1
        dx, dy, dz = d @ ex, d @ ey, d @ ez
        q1 = np.arctan2(dy, dx) - np.arctan2(u @ ey, u @ ex)
        q2 = self._sense * (np.arctan2(np.hypot(dx, dy), dz) - np.arctan2(u @ ex, u @ ez))
        return q1, q2


def wrapped(angle):
    """An angle, or an array of them, wrapped to [−π, π) [rad]."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi
