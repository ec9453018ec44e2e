"""`catchmap table`."""

from __future__ import annotations

import argparse

from catchmap.cli.checks import _check_apart, _check_file
from catchmap.cli.flags import _path
from catchmap.files import is_stdout, write_atomic


def _add_table(sub) -> None:
    p = sub.add_parser(
        "table",
        help="campaigns' results (the --json of eval or compare) as a Markdown table",
    )
    p.add_argument(
        "results",
        type=_path,
        nargs="+",
        help="the --json of eval or compare; several: one row per campaign and controller",
    )
    p.add_argument(
        "--safety",
        action="store_true",
        help="a safety tally instead: raised, declined, joint-limit margins (and all)",
    )
    p.add_argument(
        "--out", type=_path, help="write the table here (default, or -: standard output)"
    )


def _table(args: argparse.Namespace) -> None:
    from catchmap.outputs.results_file import load_results
    from catchmap.outputs.tables import campaigns_table, markdown_table, safety_table

    _check_file(args.out, "--out", stdout=True)
    inputs = {f"RESULTS {k + 1}": (path, False) for k, path in enumerate(args.results)}
    for name, given in inputs.items():
        _check_apart({name: given, "--out": (args.out, False)})
    many = [load_results(path) for path in args.results]
    if args.safety:
        text = safety_table(many)
    elif len(many) == 1:
        text = markdown_table(many[0])
    else:
        text = campaigns_table(many)
    if args.out is None:
        print(text, end="")
    else:
        write_atomic(args.out, text.encode())
        if not is_stdout(args.out):
            print(f"wrote {args.out}")
