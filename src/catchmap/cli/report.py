"""`catchmap report`."""

from __future__ import annotations

import argparse

from catchmap.cli.checks import _check_folder
from catchmap.cli.flags import _path
from catchmap.errors import CatchmapError


def _add_report(sub) -> None:
    report = sub.add_parser("report", help="a self-contained HTML report of eval/compare --json")
    report.add_argument("results", type=_path, help="the --json of catchmap eval or compare")
    report.add_argument("--out", type=_path, required=True, help="the report's folder")
    report.add_argument(
        "--replays", type=int, default=6, help="throws replayed, misses first (default 6)"
    )


def _report(args: argparse.Namespace) -> None:
    from catchmap.outputs.report import load_results, write_report

    if args.replays < 0:
        raise CatchmapError(f"--replays must be 0 or more, got {args.replays}")
    _check_folder(args.out, "--out", "report")
    results = load_results(args.results)
    print(f"wrote {write_report(results, args.out, args.replays)}")
