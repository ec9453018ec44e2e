"""MuJoCo simulation of the scene: arm torques in, ball flight with air drag, contacts."""

from __future__ import annotations

import mujoco
import numpy as np

from catchmap.arm.profiles import get_profile
from catchmap.arm.robot import HAND_OPEN, Q_READY
from catchmap.ball.flight import DEFAULT_BALL, BallParams
from catchmap.ball.throw import Throw
from catchmap.sim.scene import SceneIndex, build_model

# Share of the speed limit over which a joint's driving torque fades to zero [-].
SERVO_SPEED_BAND = 0.05


class Simulation:
    """The catching scene stepped at its 1 ms time step.

    MuJoCo's own fluid model is off (air density 0); the ball's drag and Magnus force of
    :mod:`catchmap.ball.flight` are applied as an external force at every step, so that simulation
    and flight model are the same physics.

    The arm's actuators obey the profile: torque within ±τ_max, and a speed limit like a
    velocity-saturated servo's: near ω_max the torque that drives a joint faster fades to
    zero, and beyond it the actuator brakes (back-EMF), so a joint cannot be driven, nor
    carried by gravity or its neighbours, much past its limit. MuJoCo alone would let it spin
    up without bound.

    Args:
        profile: the arm's limit profile (actuator ranges and armature).
        ball: the ball and the air.
    """

    def __init__(self, profile: str = "highspeed", ball: BallParams = DEFAULT_BALL) -> None:
        self.ball = ball
        self.model = build_model(profile, ball)
        self.data = mujoco.MjData(self.model)
        self.index = SceneIndex(self.model)
        self.dt_s = self.model.opt.timestep
        self.qd_max = np.array(get_profile(profile).qd_max)
        self.tau_max = np.array(get_profile(profile).tau_max)

    def reset(self, q_arm: np.ndarray = Q_READY, throw: Throw | None = None) -> None:
        """Arm at rest at q_arm [rad], hand open, ball at the throw's release state."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.index.arm_qpos] = q_arm
        self.data.qpos[self.index.finger_qpos] = HAND_OPEN
        self.data.ctrl[self.index.finger_act] = HAND_OPEN
        if throw is not None:
            if throw.v_release is None:
                raise ValueError("a throw without a release velocity cannot be simulated")
            adr = self.index.ball_qpos
            self.data.qpos[adr : adr + 3] = throw.p_world[0]
            self.data.qpos[adr + 3 : adr + 7] = (1.0, 0.0, 0.0, 0.0)
            dof = self.index.ball_dof
            self.data.qvel[dof : dof + 3] = throw.v_release
            self.data.qvel[dof + 3 : dof + 6] = self.ball.spin
            self.data.time = float(throw.t_s[0])
        mujoco.mj_forward(self.model, self.data)

    def step(self, tau_arm: np.ndarray, q_fingers: np.ndarray | None = None) -> None:
        """Advance one time step with arm torques [N m] (clipped by the actuators' ranges and
        cut where a joint is at its speed limit) and finger targets [rad]."""
        qd = self.data.qvel[self.index.arm_dof]
        # The torque envelope at this speed: full torque up to 95% of the limit, none at it.
        gain = self.tau_max / (SERVO_SPEED_BAND * self.qd_max)
        upper = np.clip(gain * (self.qd_max - qd), -self.tau_max, self.tau_max)
        lower = np.clip(gain * (-self.qd_max - qd), -self.tau_max, self.tau_max)
        self.data.ctrl[self.index.arm_act] = np.clip(tau_arm, lower, upper)
        if q_fingers is not None:
            self.data.ctrl[self.index.finger_act] = q_fingers
        v = self.ball_velocity()
        speed = np.linalg.norm(v)
        force = -self.ball.mass * self.ball.drag_per_speed2 * speed * v
        if self.ball.lift_coefficient > 0:
            force += self.ball.mass * self.ball.magnus_per_spin * np.cross(self.ball.spin, v)
        self.data.xfrc_applied[self.index.ball_body, :3] = force
        mujoco.mj_step(self.model, self.data)

    def arm_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Arm joint angles [rad] and velocities [rad/s], shape (4,) each."""
        return self.data.qpos[self.index.arm_qpos].copy(), self.data.qvel[self.index.arm_dof].copy()

    def ball_position(self) -> np.ndarray:
        """Ball centre in the world frame [m], shape (3,)."""
        adr = self.index.ball_qpos
        return self.data.qpos[adr : adr + 3].copy()

    def ball_velocity(self) -> np.ndarray:
        """Ball linear velocity in the world frame [m/s], shape (3,)."""
        dof = self.index.ball_dof
        return self.data.qvel[dof : dof + 3].copy()

    def ball_contacts(self) -> list[int]:
        """The geoms the ball touches now (hand, arm, pedestal or floor), by id."""
        ball_geom = self.index.ball_geom
        touching = []
        for c in self.data.contact[: self.data.ncon]:
            g1, g2 = int(c.geom[0]), int(c.geom[1])
            if ball_geom in (g1, g2):
                touching.append(g2 if g1 == ball_geom else g1)
        return touching

    def ball_in_contact(self) -> bool:
        """Whether the ball touches anything (hand, arm, pedestal or floor)."""
        return bool(self.ball_contacts())

    def body_velocity(self, body: int) -> np.ndarray:
        """World velocity of a body's origin [m/s], from MuJoCo's point Jacobian."""
        jacp = np.zeros((3, self.model.nv))
        mujoco.mj_jac(self.model, self.data, jacp, None, self.data.xpos[body], body)
        return jacp @ self.data.qvel

    def warnings(self) -> dict[str, int]:
        """MuJoCo's warnings raised so far, by name, with their counts (empty if none)."""
        return {
            name: int(self.data.warning[int(value)].number)
            for name, value in mujoco.mjtWarning.__members__.items()
            if name != "mjNWARNING" and self.data.warning[int(value)].number > 0
        }
