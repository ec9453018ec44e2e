"""MuJoCo simulation of the scene: arm torques in, ball flight with air drag, contacts."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import mujoco
import numpy as np

from catchmap import _core
from catchmap.arm.profiles import get_profile
from catchmap.arm.robot import HAND_OPEN, Q_READY
from catchmap.ball.params import DEFAULT_BALL, BallParams
from catchmap.ball.throw import Throw
from catchmap.control.guard import MAX_BALL_SPEED_MPS
from catchmap.errors import SimulationError
from catchmap.sim.scene import SceneIndex, build_model

# Share of the speed limit over which a joint's driving torque fades to zero [-].
SERVO_SPEED_BAND = 0.05
# The warnings on which MuJoCo resets the simulation (a state NaN, infinite or beyond
# 1e10): its time goes back to 0 and the throw starts over from the model's rest.
UNSTABLE_WARNINGS = ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC")
# MuJoCo's own words kept per throw (the first few say what went wrong).
_KEPT_WARNINGS = 4


class Simulation:
    """The catching scene stepped at its 1 ms time step: the world the controller faces.

    The ball flies the flight it was given until it first touches anything (DESIGN §6):

    - a generated throw flies its own dynamics here: its real ball (drag, mass, radius and
      spin, which may differ from the nominal model), its gust and its deflection, applied
      as external forces and a velocity turn (MuJoCo's fluid model is off);
    - a recorded throw is replayed: at every step before the first contact the ball's state
      is the file's flight (:class:`catchmap.ball.replay.Replay`) and a force makes MuJoCo
      integrate the flight's own acceleration over the step.

    From the first contact on the ball is a free body with its current velocity and spin,
    under gravity, its drag and its Magnus force.

    The arm's actuators obey the profile: torque within ±τ_max, and a speed limit like a
    velocity-saturated servo's: near ω_max the torque that drives a joint faster fades to
    zero, and beyond it the actuator brakes (back-EMF), so a joint cannot be driven, nor
    carried by gravity or its neighbours, much past its limit. MuJoCo alone would let it spin
    up without bound.

    Args:
        profile: the arm's limit profile (actuator ranges and armature).
        ball: the nominal ball and the air (a throw's own ball replaces it while it flies).

    Attributes (per throw): ``ball`` (the real ball), ``first_contact_s`` (when the ball
    first touched anything [s], None before), ``replay_error_m`` (the largest distance of
    the simulated ball from a replayed flight before the first contact [m]; None for
    generated throws), ``step_contacts`` (:meth:`ball_contacts` as the last step left them,
    scanned once for whoever measures the step), ``shake_accel`` (None, or an acceleration
    [m/s²], shape (3,), applied to the ball as a force by the judge's shake).
    """

    def __init__(self, profile: str = "highspeed", ball: BallParams = DEFAULT_BALL) -> None:
        self.nominal_ball = self.ball = ball
        self._drag_force, self._magnus_force = _force_factors(ball)
        self.model = build_model(profile, ball)
        self.data = mujoco.MjData(self.model)
        self.index = SceneIndex(self.model)
        self.dt_s = self.model.opt.timestep
        self.qd_max = np.array(get_profile(profile).qd_max)
        self.tau_max = np.array(get_profile(profile).tau_max)
        # The torque envelope's slope: full torque up to 95% of the limit, none at it.
        self._servo_gain = self.tau_max / (SERVO_SPEED_BAND * self.qd_max)
        self.step_contacts: list[int] = []
        self._jacp = np.zeros((3, self.model.nv))
        self._arm_qpos, self._arm_dof = _span(self.index.arm_qpos), _span(self.index.arm_dof)
        self._arm_act = _span(self.index.arm_act)
        self._arm_views = self._views()
        self._envelope = [x.tolist() for x in (self._servo_gain, self.qd_max, self.tau_max)]
        self._throw = None
        self._replay = None
        self.first_contact_s = None
        self.replay_error_m = None
        self.shake_accel = None
        self._step, self._arrays = self._scene_step(), self._state_arrays()
        self._set_forces(None)

    def reset(self, q_arm: np.ndarray = Q_READY, throw: Throw | None = None) -> None:
        """Arm at rest at q_arm [rad], hand open, ball where the throw starts (a generated
        throw's release state, a recorded one's first valid sample), time there."""
        self._set_ball(throw.ball if throw is not None and throw.ball else self.nominal_ball)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.index.arm_qpos] = q_arm
        self.data.qpos[self.index.finger_qpos] = HAND_OPEN
        self.data.ctrl[self.index.finger_act] = HAND_OPEN
        self._throw, self._replay, self._turned = throw, None, False
        self.first_contact_s, self.replay_error_m = None, None
        self.shake_accel = None
        self.step_contacts = []
        self._set_forces(throw.gust if throw is not None else None)
        if throw is not None:
            if throw.generated:
                p0, v0, t0 = throw.p_world[0], throw.v_release, float(throw.t_s[0])
            else:
                self._replay = _ReplayGrid(throw, self.dt_s)
                p0, v0, t0 = self._replay.p[0], self._replay.v[0], self._replay.t0
                self.replay_error_m = 0.0
            adr, dof = self.index.ball_qpos, self.index.ball_dof
            self.data.qpos[adr : adr + 3] = p0
            self.data.qpos[adr + 3 : adr + 7] = (1.0, 0.0, 0.0, 0.0)
            self.data.qvel[dof : dof + 3] = v0
            self.data.qvel[dof + 3 : dof + 6] = self.ball.spin
            self.data.time = t0
        mujoco.mj_forward(self.model, self.data)

    def _set_forces(self, gust) -> None:
        """The free ball's forces for the step: −m k, m k_M, and the gust's m a while it
        blows (``Gust.active``'s window)."""
        ball = self.ball
        force = np.zeros(3) if gust is None else ball.mass * np.asarray(gust.accel, dtype=float)
        start, end = (np.inf, -np.inf) if gust is None else (gust.t_s, gust.t_s + gust.duration_s)
        lift = ball.lift_coefficient > 0
        self._step.set_ball(
            self._drag_force, self._magnus_force, lift, force, start - 1e-9, end - 1e-9
        )

    def _set_ball(self, ball: BallParams) -> None:
        """The model's ball as this throw's: radius, mass and inertia."""
        self.ball = ball
        self._drag_force, self._magnus_force = _force_factors(ball)
        body, geom = self.index.ball_body, self.index.ball_geom
        self.model.geom_size[geom, 0] = ball.radius
        self.model.geom_rbound[geom] = ball.radius
        self.model.body_mass[body] = ball.mass
        self.model.body_inertia[body] = 2.0 / 3.0 * ball.mass * ball.radius**2
        # Derived constants (MuJoCo's gravity uses the subtree masses): recompute them.
        mujoco.mj_setConst(self.model, self.data)

    @property
    def in_flight(self) -> bool:
        """Whether the ball still flies its given flight (it has touched nothing yet)."""
        return self.first_contact_s is None

    def step(self, tau_arm: np.ndarray, q_fingers: np.ndarray | None = None) -> None:
        """Advance one time step with arm torques [N m] (clipped by the actuators' ranges and
        cut where a joint is at its speed limit) and finger targets [rad].

        The controls and the ball's force are the core's (``catchmap._core.SceneStep``,
        ``core/src/scene.cpp``): the free ball's drag, Magnus and gust forces, or a replayed
        flight's force (put on its samples here first), plus the judge's shake."""
        t = float(self.data.time)
        force = self._replayed_force(t) if self._replay is not None and self.in_flight else None
        if force is None:
            self._turn_if_due(t)
        extra = None if self.shake_accel is None else self.ball.mass * self.shake_accel
        qvel, ctrl, xfrc = self._arrays
        self._step.before(t, qvel, ctrl, xfrc, _floats(tau_arm, len(self._envelope[0])),
                          _floats(q_fingers, 6), force, _floats(extra, 3))  # fmt: skip
        mujoco.mj_step(self.model, self.data)
        self.step_contacts = self.ball_contacts()
        if self.in_flight and self.step_contacts:
            self.first_contact_s = t

    def _replayed_force(self, t: float) -> np.ndarray | None:
        """Put the ball on the replayed flight at time t and return the force that carries
        it along over the step; None once the file's flight has ended (the ball is free)."""
        k = self._replay.index(t)
        if k is None:
            return None
        adr, dof = self.index.ball_qpos, self.index.ball_dof
        drift = float(np.linalg.norm(self.data.qpos[adr : adr + 3] - self._replay.p[k]))
        self.replay_error_m = max(self.replay_error_m, drift)
        self.data.qpos[adr : adr + 3] = self._replay.p[k]
        self.data.qvel[dof : dof + 3] = self._replay.v[k]
        gravity = np.array([0.0, 0.0, -self.ball.gravity])
        return self.ball.mass * (self._replay.a[k] - gravity)

    def _turn_if_due(self, t: float) -> None:
        """A generated throw's deflection turns the flying ball's velocity at its time."""
        throw = self._throw
        if throw is not None and throw.deflection is not None and not self._turned:
            if self.in_flight and t >= throw.deflection.t_s - 1e-9:
                dof = self.index.ball_dof
                self.data.qvel[dof : dof + 3] = throw.deflection.apply(self.ball_velocity())
                self._turned = True

    def arm_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Arm joint angles [rad] and velocities [rad/s], shape (4,) each."""
        if self._arm_views is None:
            return self.data.qpos[self._arm_qpos].copy(), self.data.qvel[self._arm_dof].copy()
        q, qd = self._arm_views
        return q.copy(), qd.copy()

    def _views(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The arm's joints in qpos and qvel as views (they follow every step), where the
        joints are consecutive (else indexing gathers a copy: None)."""
        if isinstance(self._arm_qpos, slice) and isinstance(self._arm_dof, slice):
            return self.data.qpos[self._arm_qpos], self.data.qvel[self._arm_dof]
        return None

    def _scene_step(self):
        """The step's own work around ``mj_step``: the core's, for this scene's layout."""
        at = self.index
        indices = (at.arm_act.tolist(), at.arm_dof.tolist(), at.finger_act.tolist())
        return _core.SceneStep(*indices, int(at.ball_body), int(at.ball_dof), *self._envelope)

    def _state_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """mjData's qvel, ctrl and xfrc_applied as views (the core's step writes into them)."""
        return self.data.qvel, self.data.ctrl, self.data.xfrc_applied

    def __getstate__(self) -> dict:
        # Views would be copied as arrays of their own: taken again from the copy's data;
        # the core's step is made again from the same settings.
        return {**self.__dict__, "_arm_views": None, "_arrays": None, "_step": None}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._arm_views = self._views()
        self._step, self._arrays = self._scene_step(), self._state_arrays()
        self._set_forces(self._throw.gust if self._throw is not None else None)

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
        ncon = self.data.ncon
        if ncon == 0:
            return []
        ball = self.index.ball_geom
        pairs = self.data.contact.geom[:ncon].tolist()
        return [b if a == ball else a for a, b in pairs if a == ball or b == ball]

    def ball_in_contact(self) -> bool:
        """Whether the ball touches anything (hand, arm, pedestal or floor)."""
        return bool(self.ball_contacts())

    def body_velocity(self, body: int) -> np.ndarray:
        """World velocity of a body's origin [m/s], from MuJoCo's point Jacobian."""
        jacp = self._jacp  # mj_jac clears it first
        mujoco.mj_jac(self.model, self.data, jacp, None, self.data.xpos[body], body)
        return jacp @ self.data.qvel

    def instability(self) -> str:
        """What MuJoCo found unstable since the last :meth:`reset` (the warnings of
        :data:`UNSTABLE_WARNINGS`, with the part of the scene each concerns), in words;
        "" where it found nothing."""
        found = []
        for name in UNSTABLE_WARNINGS:
            warning = self.data.warning[int(mujoco.mjtWarning.__members__[name])]
            if warning.number > 0:
                what = "position" if name == "mjWARN_BADQPOS" else "velocity or acceleration"
                part = self._part(int(warning.lastinfo), name == "mjWARN_BADQPOS")
                found.append(f"{name} ({what} of {part} not finite or huge)")
        return ", ".join(found)

    def _part(self, index: int, in_qpos: bool) -> str:
        """What a qpos index (``in_qpos``) or a DOF index belongs to, in words."""
        at = self.index
        arm, fingers = (at.arm_qpos, at.finger_qpos) if in_qpos else (at.arm_dof, at.finger_dof)
        ball, size = (at.ball_qpos, 7) if in_qpos else (at.ball_dof, 6)
        if ball <= index < ball + size:
            return "the ball"
        if index in arm.tolist():
            return f"J{arm.tolist().index(index) + 1}"
        if index in fingers.tolist():
            return "a finger joint"
        return f"{'qpos' if in_qpos else 'DOF'} {index}"

    def warnings(self) -> dict[str, int]:
        """MuJoCo's warnings raised so far, by name, with their counts (empty if none)."""
        return {
            name: int(self.data.warning[int(value)].number)
            for name, value in mujoco.mjtWarning.__members__.items()
            if name != "mjNWARNING" and self.data.warning[int(value)].number > 0
        }


def _span(index: np.ndarray):
    """A slice for consecutive indices (a view, not a gather), else the indices."""
    start = int(index[0])
    consecutive = np.array_equal(index, np.arange(start, start + len(index)))
    return slice(start, start + len(index)) if consecutive else index


def _force_factors(ball: BallParams) -> tuple[float, float]:
    """−m k and m k_M of a ball: its drag force over |v| v and its Magnus force over ω × v."""
    return -ball.mass * ball.drag_per_speed2, ball.mass * ball.magnus_per_spin


def _floats(value, n: int) -> np.ndarray | None:
    """``value`` as a contiguous float64 array of ``n`` (None stays None)."""
    if value is None:
        return None
    if type(value) is np.ndarray and value.dtype == np.float64 and value.flags.c_contiguous:
        if value.shape == (n,):
            return value
    return np.ascontiguousarray(np.asarray(value, dtype=float).reshape(n))


@contextmanager
def mujoco_warnings() -> Iterator[list[str]]:
    """MuJoCo's warnings, while the block runs, kept (the first few) in the list it yields
    rather than printed and appended to a ``MUJOCO_LOG.TXT`` in the current folder, a file
    nobody asked for. MuJoCo's handler is one per process: the previous one comes back."""
    said: list[str] = []

    def keep(message: str) -> None:
        if len(said) < _KEPT_WARNINGS:
            said.append(" ".join(message.split()))

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(keep)
    try:
        yield said
    finally:
        mujoco.set_mju_user_warning(previous)


class _ReplayGrid:
    """A replayed flight sampled at the simulation's steps: p, v, a at t0 + k dt.

    Raises:
        SimulationError: the flight is faster than any ball's (``MAX_BALL_SPEED_MPS``):
            samples that jump, which MuJoCo cannot carry a ball along (its contacts at
            such speeds blow up).
    """

    def __init__(self, throw: Throw, dt_s: float) -> None:
        from catchmap.ball.replay import Replay

        replay = Replay(throw)
        self.t0, self.dt_s = replay.t_start, dt_s
        t, self.p, self.v, a = replay.grid(dt_s)
        speed = np.sqrt(np.sum(self.v * self.v, axis=1))
        fastest = int(np.argmax(speed))
        if not speed[fastest] <= MAX_BALL_SPEED_MPS:
            raise SimulationError(
                f"throw {throw.name!r}: its recorded flight moves at {speed[fastest]:.3g} m/s "
                f"at t = {t[fastest]:.3f} s, faster than a ball ({MAX_BALL_SPEED_MPS:g} m/s): "
                "samples that jump; check the throw's rows there"
            )
        # The constant acceleration that carries the ball from each step's state to the next
        # step's position: MuJoCo's step then lands on the flight, whatever its curvature.
        self.a = a.copy()
        self.a[:-1] = 2.0 * (self.p[1:] - self.p[:-1] - self.v[:-1] * dt_s) / dt_s**2

    def index(self, t: float) -> int | None:
        """The grid index of step time t, None past the flight's end."""
        k = round((t - self.t0) / self.dt_s)
        return k if 0 <= k < len(self.p) else None
