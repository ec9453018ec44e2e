"""`catchmap scene`."""

from __future__ import annotations

import argparse

from catchmap.arm.profiles import DEFAULT_PROFILE, PROFILES
from catchmap.cli.checks import _check_file
from catchmap.cli.flags import _path
from catchmap.errors import CatchmapError
from catchmap.files import is_stdout, write_atomic


def _add_scene(sub) -> None:
    scene = sub.add_parser("scene", help="write the MuJoCo scene as MJCF XML")
    scene.add_argument("--profile", choices=sorted(PROFILES), default=DEFAULT_PROFILE)
    scene.add_argument("--out", type=_path, required=True, help="output .xml file")


def _scene(args: argparse.Namespace) -> None:
    from catchmap.sim.scene import build_spec

    _check_file(args.out, "--out", stdout=True)
    spec = build_spec(args.profile)
    spec.compile()
    try:
        write_atomic(args.out, spec.to_xml())
    except OSError as exc:
        raise CatchmapError(f"cannot write {args.out}: {exc.strerror}") from None
    if not is_stdout(args.out):
        print(f"wrote {args.out}")
