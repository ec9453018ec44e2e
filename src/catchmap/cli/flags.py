"""The flags several commands share, and the parser that refuses in one line."""

from __future__ import annotations

import argparse
from pathlib import Path

from catchmap.arm.profiles import DEFAULT_PROFILE, PROFILES
from catchmap.perception.pipeline import VISION_MODES


class _Parser(argparse.ArgumentParser):
    """argparse, with its refusals in one line (``catchmap eval: error: ...``), exit 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}; see {self.prog} --help\n")


def _path(text: str) -> Path:
    """A path flag's value; an empty one (which would name the current folder) refused."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path names no file; give a path")
    return Path(text)


def _add_vision(parser) -> None:
    parser.add_argument(
        "--vision",
        choices=VISION_MODES,
        default="stereo",
        help="what the controller sees (default: stereo cameras + estimator)",
    )


def _add_scenario(parser, default: str = "paper") -> None:
    from catchmap.ball.scenarios import SCENARIOS

    said = {
        "paper": "paper, the paper's throws",
        "thrower": "thrower, released in front of the arm and aimed at no catching surface",
    }
    parser.add_argument(
        "--scenario",
        choices=list(SCENARIOS),
        help=f"family of generated throws (default: {said.get(default, default)})",
    )


def _add_controller(parser) -> None:
    from catchmap.control.registry import CONTROLLERS

    parser.add_argument(
        "--controller",
        choices=list(CONTROLLERS),
        default="direct",
        help="the catching controller (default: direct, the learned direct mapping)",
    )


def _add_report_flag(parser) -> None:
    parser.add_argument(
        "--report",
        type=_path,
        help="also write an HTML report of the results here (index.html, assets/)",
    )


def _add_throw_source(parser, default_scenario: str = "paper") -> None:
    """--n, --seed, --profile, --throws, --scenario (its help saying ``default_scenario``,
    which the command sets), --mapping."""
    parser.add_argument("--n", type=int, help="number of generated throws (default 100)")
    parser.add_argument(
        "--seed", type=int, help="seed of the generated throws (default 2; not with --throws)"
    )
    parser.add_argument("--profile", choices=sorted(PROFILES), default=DEFAULT_PROFILE)
    parser.add_argument(
        "--throws", type=_path, help="throw file or folder instead of generated ones"
    )
    _add_scenario(parser, default_scenario)
    parser.add_argument("--mapping", type=_path, help="mapping file (default: the shipped one)")


def _add_run(parser) -> None:
    parser.add_argument(
        "--workers",
        type=int,
        default=0,
        help="processes or Ray actors (default: all cores, at most the cores; with "
        "--address: all the cluster's CPUs)",
    )
    parser.add_argument(
        "--backend",
        choices=("process", "ray"),  # catchmap.evaluation.campaign.BACKENDS, not imported here
        default="process",
        help="where throws run: local processes, or Ray actors holding one rig each "
        "(pip install 'catchmap[ray]')",
    )
    parser.add_argument(
        "--address",
        help="with --backend ray: the Ray cluster's address, HOST:6379 (default: start a "
        "local Ray on loopback)",
    )


def _add_joint_flags(parser) -> None:
    """What stands between the arm and the controller (catchmap.sim.joints.JointConfig)."""
    parser.add_argument(
        "--encoder",
        type=float,
        help="joint encoder resolution [rad], one for every joint (default: the WAM's, "
        "3.65e-5 to 8.52e-5; 0: exact angles)",
    )
    parser.add_argument(
        "--velocity-filter",
        type=float,
        help="corner of the low-pass on the encoders' backward difference [rad/s] "
        "(default 1000; libbarrett's is 180; 0: exact velocities)",
    )
    parser.add_argument(
        "--actuation-delay",
        type=float,
        help="from a command to its torque [s], whole time steps (default 0.001; 0: none)",
    )
    parser.add_argument(
        "--torque-bandwidth",
        type=float,
        help="first-order lag of the applied torque [Hz] (default 0: none)",
    )
    parser.add_argument(
        "--exact-joints",
        action="store_true",
        help="the simulation's exact joints and the torque at once (no encoders, no delay)",
    )


def _add_camera_flags(parser) -> None:
    parser.add_argument(
        "--pixel-noise", type=float, help="pixel intensity noise, fraction of full scale (0.05)"
    )
    parser.add_argument("--latency", type=float, help="vision latency [s] (default 0.002)")
    parser.add_argument("--fps", type=float, help="camera frame rate [Hz], 30-1000 (default 1000)")
    parser.add_argument("--clutter", type=float, help="background clutter, fraction of full scale")
    parser.add_argument(
        "--distractor", action="store_true", help="a static ball-like blob in each camera"
    )
    parser.add_argument("--frame-loss", type=float, help="probability of a lost frame (default 0)")
    parser.add_argument(
        "--calibration-deg",
        type=float,
        help="each camera's calibration error in rotation [deg] (default 0.1)",
    )
    parser.add_argument(
        "--calibration-mm",
        type=float,
        help="each camera's calibration error in position [mm] (default 0.5)",
    )
    parser.add_argument(
        "--focal-error",
        type=float,
        help="each camera's focal length error, a fraction (default 0.001)",
    )
    parser.add_argument(
        "--lens-k1",
        type=float,
        help="the lenses' radial distortion k1, OpenCV's (default -0.1: a mild barrel)",
    )
    parser.add_argument(
        "--lens-k2", type=float, help="the lenses' radial distortion k2 (default 0)"
    )
    parser.add_argument(
        "--distortion-error",
        type=float,
        help="the calibration's lens coefficients' error, a fraction (default 0.02)",
    )
    parser.add_argument(
        "--frame-jitter",
        type=float,
        help="standard deviation of each exposure's time error [s] (default 12e-6)",
    )
