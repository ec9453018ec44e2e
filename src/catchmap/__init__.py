"""catchmap: robotic catching by a direct mapping from visual information to motor commands.

The pipeline, in module order: ``robot`` (arm model, limits, dynamics), ``ball`` (flight and
throws), ``throw_file`` (CSV recordings), ``scene`` (MuJoCo scene), ``sim`` (simulation),
``render`` (pictures), ``demo``.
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
