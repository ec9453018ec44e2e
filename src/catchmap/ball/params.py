"""The ball and the air it flies through."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from catchmap.errors import InvalidParameter


@dataclass(frozen=True)
class BallParams:
    """The ball and the air it flies through (DESIGN §2: rubber ball of the paper).

    Attributes:
        radius: [m]. mass: [kg]. drag_coefficient: C_d [-]. air_density: [kg/m³].
        gravity: magnitude of g in [m/s²], acting along −z.
        lift_coefficient: Magnus lift per unit spin ratio C_L/(rω/|v|) [-]; 0 disables it.
        spin: angular velocity of the ball in the world frame [rad/s], shape (3,).
    """

    radius: float = 0.04
    mass: float = 0.06
    drag_coefficient: float = 0.5
    air_density: float = 1.2
    gravity: float = 9.81
    lift_coefficient: float = 0.0
    spin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("radius", "mass", "air_density", "gravity"):
            if not getattr(self, name) > 0:
                raise InvalidParameter(f"ball {name} must be positive, got {getattr(self, name)}")
        if self.drag_coefficient < 0 or self.lift_coefficient < 0:
            raise InvalidParameter("ball drag and lift coefficients must be non-negative")

    @property
    def drag_per_speed2(self) -> float:
        """k in a_drag = −k |v| v, [1/m]: ρ C_d A / (2 m)."""
        area = np.pi * self.radius**2
        return 0.5 * self.air_density * self.drag_coefficient * area / self.mass

    @property
    def magnus_per_spin(self) -> float:
        """k_M in a_Magnus = k_M ω × v, [-]: ρ C_L A r / (2 m) for C_L ∝ r|ω|/|v|."""
        area = np.pi * self.radius**2
        return 0.5 * self.air_density * self.lift_coefficient * area * self.radius / self.mass


DEFAULT_BALL = BallParams()


def varied(
    ball: BallParams, drag_factor: float, mass_factor: float, radius_factor: float, spin=None
) -> BallParams:
    """The same ball with its drag coefficient, mass and radius scaled (a real ball differs
    from the nominal model), and optionally a spin [rad/s]."""
    return replace(
        ball,
        drag_coefficient=ball.drag_coefficient * drag_factor,
        mass=ball.mass * mass_factor,
        radius=ball.radius * radius_factor,
        spin=ball.spin if spin is None else tuple(float(w) for w in spin),
    )
