"""A recorded flight as the simulation replays it: the samples as given, interpolated by a
cubic spline (C², through every valid sample; gaps bridged smoothly), never refitted."""

from __future__ import annotations

import numpy as np

from catchmap.ball.throw import Throw
from catchmap.errors import UnreachableThrow

MIN_REPLAY_SAMPLES = 4


class Replay:
    """The interpolated flight of a throw's valid samples.

    Attributes:
        t_start, t_end: the first and last valid samples' times [s]: the ball appears at
        the first and is free after the last.
    """

    def __init__(self, throw: Throw) -> None:
        from scipy.interpolate import CubicSpline

        valid = np.all(np.isfinite(throw.p_world), axis=1)
        if valid.sum() < MIN_REPLAY_SAMPLES:
            raise UnreachableThrow(
                f"throw {throw.name!r} has {int(valid.sum())} valid samples; a replay needs "
                f"at least {MIN_REPLAY_SAMPLES}"
            )
        t = throw.t_s[valid]
        self.spline = CubicSpline(t, throw.p_world[valid], axis=0, bc_type="not-a-knot")
        self.t_start, self.t_end = float(t[0]), float(t[-1])

    def state(self, t_s):
        """Position [m], velocity [m/s] and acceleration [m/s²] at times t_s, shape (..., 3)."""
        return self.spline(t_s), self.spline(t_s, 1), self.spline(t_s, 2)

    def grid(self, dt_s: float):
        """Times t_start + k dt_s up to t_end [s], and positions [m], velocities [m/s] and
        accelerations [m/s²] there."""
        t = self.t_start + dt_s * np.arange(int(np.floor((self.t_end - self.t_start) / dt_s)) + 1)
        return (t, *self.state(t))
