"""catchmap: robotic catching by a direct mapping from visual information to motor commands.

How a ball becomes a joint torque, one folder per stage, in pipeline order:

- ``arm``: the arm from its URDF in Pinocchio (kinematics, dynamics, limit profiles), and
  the same recursions as CasADi expressions.
- ``ball``: the ball's flight (drag, Magnus), generated throws, throw files, motion capture.
- ``perception``: cameras, the ball's image and its detection, triangulation, the
  estimator, and what the controller is given to see.
- ``mapping``: q_d = f(r_o): its structure and basis, l_c and its inverse, the start
  correction, traces and feasibility, the generated-C cycle, learned mapping files.
- ``control``: the 1 kHz controller protocol, the direct-mapping controller and its phases.

Offline, apart from the 1 kHz path:

- ``learning``: α* of eq. 11 (build the problem, solve it, report).
- ``sim``: the MuJoCo scene, its simulation and rendering.
- ``evaluation``: one throw end to end, what is measured and judged, campaigns, statistics.
- ``outputs``: the demo and the paper's figures; the CLI is ``catchmap.cli``.

The core nouns are importable from here (``from catchmap import Robot, CatchController``);
each is loaded on first use, so ``import catchmap`` stays cheap.
"""

import importlib
import os

# MuJoCo fixes its OpenGL backend when it is first imported. Without a display, offscreen
# rendering needs EGL (or OSMesa); a user's own MUJOCO_GL choice is kept.
if "DISPLAY" not in os.environ:
    os.environ.setdefault("MUJOCO_GL", "egl")

from catchmap.errors import (
    CatchmapError,
    InvalidParameter,
    MappingError,
    MappingFileError,
    SimulationError,
    ThrowFileError,
    UnreachableThrow,
)

__version__ = "0.1.0"

# Public name -> the module that defines it, in pipeline order.
_API = {
    "Robot": "catchmap.arm.robot",
    "ArmProfile": "catchmap.arm.profiles",
    "PROFILES": "catchmap.arm.profiles",
    "get_profile": "catchmap.arm.profiles",
    "Throw": "catchmap.ball.throw",
    "BallParams": "catchmap.ball.flight",
    "Scenario": "catchmap.ball.scenarios",
    "generate_throws": "catchmap.ball.scenarios",
    "SCENARIOS": "catchmap.ball.scenarios",
    "read_throws": "catchmap.ball.throw_file",
    "write_throw": "catchmap.ball.throw_file",
    "BallEstimator": "catchmap.perception.estimator",
    "StereoVision": "catchmap.perception.stereo",
    "VisionConfig": "catchmap.perception.stereo",
    "MappingSpec": "catchmap.mapping.spec",
    "Mapping": "catchmap.mapping.mapping",
    "trace_throw": "catchmap.mapping.trace",
    "catch_feasibility": "catchmap.mapping.trace",
    "LearnedMapping": "catchmap.mapping.learned",
    "load_mapping": "catchmap.mapping.learned",
    "load_default_mapping": "catchmap.mapping.learned",
    "save_mapping": "catchmap.mapping.learned",
    "learn_mapping": "catchmap.learning.learn",
    "LearnConfig": "catchmap.learning.learn",
    "Controller": "catchmap.control.types",
    "BallState": "catchmap.control.types",
    "JointState": "catchmap.control.types",
    "Command": "catchmap.control.types",
    "CatchController": "catchmap.control.direct",
    "ControllerConfig": "catchmap.control.direct",
    "HoldPose": "catchmap.control.hold_pose",
    "Simulation": "catchmap.sim.simulation",
    "run_throw": "catchmap.evaluation.episode",
    "build_rig": "catchmap.evaluation.episode",
    "ThrowRecord": "catchmap.evaluation.record",
    "evaluate_many": "catchmap.evaluation.campaign",
    "Summary": "catchmap.evaluation.stats",
}

__all__ = [
    *_API,
    "CatchmapError",
    "InvalidParameter",
    "MappingError",
    "MappingFileError",
    "SimulationError",
    "ThrowFileError",
    "UnreachableThrow",
]


def __getattr__(name: str):
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'catchmap' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
