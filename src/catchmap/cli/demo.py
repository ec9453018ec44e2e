"""`catchmap demo`."""

from __future__ import annotations

import argparse
from pathlib import Path

from catchmap.arm.profiles import DEFAULT_PROFILE, PROFILES
from catchmap.cli.flags import _add_controller, _add_vision, _path


def _add_demo(sub) -> None:
    demo = sub.add_parser("demo", help="catch a default throw in simulation, with plots")
    demo.add_argument("--out", type=_path, default=Path("catchmap-demo"), help="output folder")
    demo.add_argument("--profile", choices=sorted(PROFILES), default=DEFAULT_PROFILE)
    demo.add_argument("--seed", type=int, default=0, help="seed of the throw")
    _add_controller(demo)
    _add_vision(demo)


def _demo(args: argparse.Namespace) -> None:
    from catchmap.files import check_folder
    from catchmap.outputs.demo import run_demo

    check_folder(args.out, "demo", "--out")

    result = run_demo(
        args.out,
        profile=args.profile,
        seed=args.seed,
        vision=args.vision,
        controller=args.controller,
    )
    print(result.summary())
