"""The `catchmap` command line: one module per command, each parsing its flags, calling
the API and printing; `main` dispatches and turns errors and interruptions into one line."""

from __future__ import annotations

import argparse
import sys

from catchmap.cli.checks import _check_environment, _one_line, _stdout_outputs
from catchmap.cli.compare import _add_compare, _compare
from catchmap.cli.demo import _add_demo, _demo
from catchmap.cli.eval import _add_eval, _eval
from catchmap.cli.figure2 import _add_figure2, _figure2
from catchmap.cli.flags import _Parser
from catchmap.cli.learn import _add_learn, _learn
from catchmap.cli.mocap import _add_mocap, _mocap
from catchmap.cli.report import _add_report, _report
from catchmap.cli.scene import _add_scene, _scene
from catchmap.cli.table import _add_table, _table
from catchmap.cli.throws import _add_throws, _throws
from catchmap.errors import CatchmapError, Interrupted


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="catchmap",
        description="Robotic catching by a direct mapping from vision to joint commands.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in (
        _add_demo,
        _add_eval,
        _add_compare,
        _add_report,
        _add_mocap,
        _add_throws,
        _add_learn,
        _add_figure2,
        _add_scene,
        _add_table,
    ):
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (errors a user caused print one line,
    an interruption too, status 130)."""
    args = _parser().parse_args(argv)
    handlers = {
        "demo": _demo,
        "eval": _eval,
        "compare": _compare,
        "report": _report,
        "throws": _throws,
        "mocap": _mocap,
        "learn": _learn,
        "figure2": _figure2,
        "scene": _scene,
        "table": _table,
    }
    from catchmap.files import signals_latched, standard_output_kept

    try:
        with signals_latched():
            seed = getattr(args, "seed", None)
            if seed is not None:
                from catchmap.ball.scenarios import MAX_SEED

                if not 0 <= seed <= MAX_SEED:
                    raise CatchmapError(f"--seed must be in [0, {MAX_SEED}], got {seed}")
            _check_environment()
            with standard_output_kept(_stdout_outputs(args)):
                handlers[args.command](args)
    except CatchmapError as exc:
        said = "" if isinstance(exc, Interrupted) else "error: "
        print(f"catchmap {args.command}: {said}{_one_line(exc)}", file=sys.stderr)
        return 130 if isinstance(exc, Interrupted) else 1
    except KeyboardInterrupt:
        print(
            f"catchmap {args.command}: interrupted; nothing half-written was left "
            "(outputs are written whole or not at all)",
            file=sys.stderr,
        )
        return 130
    return 0
