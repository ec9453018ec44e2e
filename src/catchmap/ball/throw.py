"""A throw: a sampled ball flight in the world frame, generated or recorded."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Throw:
    """A sampled ball flight in the world frame (DESIGN §3).

    Attributes:
        t_s: sample times in [s], shape (n,), strictly increasing.
        p_world: ball centre in [m], shape (n, 3); a row of NaN marks a missing sample.
        name: a label (file stem, or ``seed-index`` for generated throws).
        p_aim: the point of the catching surface the throw was aimed at in [m], shape (3,),
            or None for recorded throws.
        v_release: the ball's velocity at ``t_s[0]`` in [m/s], shape (3,), when known
            (generated throws), else None.
    """

    t_s: np.ndarray
    p_world: np.ndarray
    name: str = ""
    p_aim: np.ndarray | None = field(default=None)
    v_release: np.ndarray | None = field(default=None)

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
