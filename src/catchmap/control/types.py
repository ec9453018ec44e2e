"""What a controller is: the messages of the 1 kHz loop and the :class:`Controller` protocol.

A controller sees only its sensors: the ball as whatever perceives it reports it
(:class:`BallState`) and the arm's measured joints (:class:`JointState`); it answers with a
:class:`Command`. Evaluation knows controllers through this protocol only (DESIGN §6).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class BallState:
    """What the vision side reports at one instant (world frame).

    Attributes:
        t_s: time the state refers to [s]. p: position [m], v: velocity [m/s],
        a: acceleration [m/s²], shape (3,) each. valid: False when there is no track.
    """

    t_s: float
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    valid: bool = True


@dataclass(frozen=True)
class JointState:
    """Measured arm state: q [rad], qd [rad/s], shape (m,) each."""

    q: np.ndarray
    qd: np.ndarray


@dataclass(frozen=True)
class Command:
    """One cycle's output.

    Attributes:
        tau: arm torques [N m], within the limits, shape (m,).
        q_fingers: finger position targets [rad], shape (6,).
        phase: the controller's phase after this cycle (``wait``, ``track``, ``follow``,
            ``brake``, ``hold``; a controller may name its own).
        q_des, qd_des: the reference the torque tracks [rad], [rad/s], shape (m,).
        started: True on the one cycle where the controller takes the ball and starts its
            motion (the motion start t0).
        catch_fraction: set on the one cycle where the controller declares the catch: where
            within the last control period it happened (1 = now) [-]; else None.
        failure: why the controller gave up on the catch ("" while it has not).
    """

    tau: np.ndarray
    q_fingers: np.ndarray
    phase: str
    q_des: np.ndarray
    qd_des: np.ndarray
    started: bool = False
    catch_fraction: float | None = None
    failure: str = ""


@runtime_checkable
class Controller(Protocol):
    """A catching controller, stepped at 1 kHz.

    ``reset()`` before each throw; ``step(time_s, ball, joints)`` once per control cycle
    with the time [s], the ball as perceived (None or ``valid=False``: no track) and the
    measured joints, returning the :class:`Command` to apply until the next cycle.

    A controller may also have ``watching``, whether it still uses the ball it is given:
    once it is False, the rest of the throw's cycles get ``ball=None`` and the cameras are
    not simulated for them (:func:`catchmap.evaluation.episode.simulate`), until
    ``reset()``. Without it, every cycle gets the ball as perceived.
    """

    def reset(self) -> None: ...

    def step(self, time_s: float, ball: BallState | None, joints: JointState) -> Command: ...
