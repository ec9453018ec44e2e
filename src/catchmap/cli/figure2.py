"""`catchmap figure2`."""

from __future__ import annotations

import argparse
from pathlib import Path

from catchmap.arm.profiles import DEFAULT_PROFILE, PROFILES
from catchmap.cli.checks import _check_folder
from catchmap.cli.common import _check_mapping
from catchmap.cli.flags import _path


def _add_figure2(sub) -> None:
    fig2 = sub.add_parser("figure2", help="reproduce Fig. 2: the elbow, optimized vs not")
    fig2.add_argument("--out", type=_path, default=Path("catchmap-figures"), help="output folder")
    fig2.add_argument("--profile", choices=sorted(PROFILES), default=DEFAULT_PROFILE)
    fig2.add_argument("--seed", type=int, default=0, help="seed of the throw")
    fig2.add_argument("--mapping", type=_path, help="mapping file (default: the shipped one)")


def _figure2(args: argparse.Namespace) -> None:
    from catchmap.outputs.figures import figure2

    _check_folder(args.out, "--out", "figure2")
    if args.mapping is not None:
        _check_mapping(args)
    print(
        figure2(args.out, profile=args.profile, seed=args.seed, mapping_path=args.mapping).summary()
    )
