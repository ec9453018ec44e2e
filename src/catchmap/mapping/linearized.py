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
