"""catchmap: robotic catching by a direct mapping from visual information to motor commands.

How a ball becomes a joint torque, module by module: ``robot`` (arm model, limits,
dynamics), ``ball`` (flight, throws), ``throw_file`` and ``mocap`` (recorded throws),
``scene`` and ``sim`` (MuJoCo), ``vision`` (cameras, centroids, triangulation), ``estimate``
(ball state), ``mapping`` (q_d = f(r_o)), ``fast`` (its generated-C cycle), ``learn`` and
``mapping_file`` (α* of eq. 11), ``control`` (the 1 kHz controller), ``evaluate`` (catching
in simulation), ``render``, ``figures``, ``demo`` and the CLI in ``__main__``.
"""

import os

# MuJoCo fixes its OpenGL backend when it is first imported. Without a display, offscreen
# rendering needs EGL (or OSMesa); a user's own MUJOCO_GL choice is kept.
if "DISPLAY" not in os.environ:
    os.environ.setdefault("MUJOCO_GL", "egl")

from catchmap.ball import BallParams, Scenario, Throw, generate_throws
from catchmap.errors import CatchmapError
from catchmap.robot import PROFILES, Robot, get_profile

__version__ = "0.1.0"

__all__ = [
    "PROFILES",
    "BallParams",
    "CatchmapError",
    "Robot",
    "Scenario",
    "Throw",
    "generate_throws",
    "get_profile",
]
