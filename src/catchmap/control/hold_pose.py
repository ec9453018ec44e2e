"""A controller that holds one pose with the hand open: the arm frozen, an experiment
without the mapping (and the smallest example of the :class:`Controller` protocol)."""

from __future__ import annotations

import numpy as np

from catchmap.arm.robot import HAND_OPEN, Q_READY, Robot
from catchmap.control.direct import ControllerConfig
from catchmap.control.servo import Servo
from catchmap.control.types import BallState, Command, JointState


class HoldPose:
    """Gravity compensation plus PD on a fixed pose, whatever the ball does.

    Args:
        robot: the arm. q_hold: the pose [rad], shape (m,). config: its gains.
    """

    def __init__(
        self,
        robot: Robot,
        q_hold: np.ndarray = Q_READY,
        config: ControllerConfig | None = None,
    ) -> None:
        self.robot = robot
        self.q_hold = np.asarray(q_hold, dtype=float)
        config = config or ControllerConfig()
        self.servo = Servo(np.array(config.kp), np.array(config.kd), robot.tau_max)

    def reset(self) -> None:
        """Nothing to forget."""

    def step(self, time_s: float, ball: BallState | None, joints: JointState) -> Command:
        """Hold the pose: the arm is at rest from the start."""
        zero = np.zeros(self.robot.nq)
        tau = self.servo.torque(
            self.robot.gravity(joints.q), self.q_hold, zero, joints.q, joints.qd
        )
        return Command(tau, np.array(HAND_OPEN), "hold", self.q_hold.copy(), zero)
