"""`catchmap table`."""

from __future__ import annotations

import argparse

from catchmap.cli.checks import _check_apart, _check_file
from catchmap.cli.flags import _path
from catchmap.files import is_stdout, write_atomic


def _add_table(sub) -> None:
    p = sub.add_parser(
        "table",
        help="a campaign's results (the --json of eval or compare) as a Markdown table",
    )
    p.add_argument("results", type=_path, help="the --json of eval or compare")
    p.add_argument(
        "--out", type=_path, help="write the table here (default, or -: standard output)"
    )


def _table(args: argparse.Namespace) -> None:
    from catchmap.outputs.results_file import load_results
    from catchmap.outputs.tables import markdown_table

    _check_file(args.out, "--out", stdout=True)
    _check_apart({"RESULTS": (args.results, False), "--out": (args.out, False)})
    text = markdown_table(load_results(args.results))
    if args.out is None:
        print(text, end="")
    else:
        write_atomic(args.out, text.encode())
        if not is_stdout(args.out):
            print(f"wrote {args.out}")
