"""A throw: a sampled ball flight in the world frame, generated or recorded, with what
disturbs it (for generated throws, the dynamics the simulation flies)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from catchmap.ball.params import BallParams


@dataclass(frozen=True)
class Gust:
    """A wind gust: a constant acceleration of the ball for a while.

    Attributes:
        t_s: start [s]. duration_s: how long [s]. accel: the acceleration [m/s²], (3,).
    """

    t_s: float
    duration_s: float
    accel: tuple[float, float, float]

    def active(self, t_s: float) -> bool:
        """Whether the gust blows at time t_s (start included, end excluded)."""
        return self.t_s - 1e-9 <= t_s < self.t_s + self.duration_s - 1e-9


@dataclass(frozen=True)
class Deflection:
    """The ball's velocity turned at one instant, as by a net or a racket.

    Attributes:
        t_s: when [s]. rotation: the rotation applied to the velocity, shape (3, 3).
        angle_deg: its angle [deg], for reports.
    """

    t_s: float
    rotation: tuple
    angle_deg: float

    @classmethod
    def about(cls, t_s: float, axis: np.ndarray, angle_rad: float) -> Deflection:
        """A turn by ``angle_rad`` about the unit ``axis`` (Rodrigues)."""
        k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        R = np.eye(3) + np.sin(angle_rad) * K + (1 - np.cos(angle_rad)) * K @ K
        return cls(float(t_s), tuple(map(tuple, R)), float(np.degrees(angle_rad)))

    def apply(self, v: np.ndarray) -> np.ndarray:
        """The turned velocity."""
        return np.asarray(self.rotation) @ v


@dataclass(frozen=True)
class Throw:
    """A sampled ball flight in the world frame (DESIGN §3).

    Attributes:
        t_s: sample times in [s], shape (n,), strictly increasing.
        p_world: ball centre in [m], shape (n, 3); a row of NaN marks a missing sample.
        name: a label (file stem, or ``seed-index`` for generated throws).
        p_aim: the point the throw was aimed at in [m] (on the catching surface, or in the
            family's aim box), shape (3,),
            or None for recorded throws.
        v_release: the ball's velocity at ``t_s[0]`` in [m/s], shape (3,), for generated
            throws (which the simulation flies by their dynamics); None for recorded ones
            (which it replays from the samples).
        ball: the real ball of a generated throw (drag, mass, radius, spin), which may
            differ from the estimator's nominal model; None: the nominal ball.
        gust, deflection: what disturbs a generated flight (None: nothing).
        family: the scenario it was generated from ("" if recorded).
    """

    t_s: np.ndarray
    p_world: np.ndarray
    name: str = ""
    p_aim: np.ndarray | None = field(default=None)
    v_release: np.ndarray | None = field(default=None)
    ball: BallParams | None = None
    gust: Gust | None = None
    deflection: Deflection | None = None
    family: str = ""

    def __post_init__(self) -> None:
        t = np.array(self.t_s, dtype=float)
        p = np.array(self.p_world, dtype=float).reshape(-1, 3)
        t.flags.writeable = False
        p.flags.writeable = False
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "p_world", p)
        for name in ("p_aim", "v_release"):
            if getattr(self, name) is not None:
                a = np.array(getattr(self, name), dtype=float).reshape(3)
                a.flags.writeable = False
                object.__setattr__(self, name, a)

    @property
    def generated(self) -> bool:
        """Whether the simulation flies this throw by its dynamics (else it replays it)."""
        return self.v_release is not None
