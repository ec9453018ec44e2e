"""`catchmap eval`."""

from __future__ import annotations

import argparse

from catchmap.cli.campaign import _eval_stream, _interrupted, _stream_path
from catchmap.cli.checks import _check_apart, _check_file, _check_folder
from catchmap.cli.common import (
    _check_mapping,
    _checked_backend,
    _checked_counts,
    _eval_throws,
    _joint_config,
    _maybe_report,
    _results_name,
    _say_wrote,
    _source,
    _throw_source,
    _vision_config,
)
from catchmap.cli.flags import (
    _add_camera_flags,
    _add_controller,
    _add_joint_flags,
    _add_report_flag,
    _add_run,
    _add_throw_source,
    _add_vision,
    _path,
)
from catchmap.errors import CatchmapError, Interrupted
from catchmap.files import write_json

# The family `eval` generates when none is named: aimed at no controller's surface (issue
# 29); `compare` and `demo` keep the paper's.
DEFAULT_SCENARIO = "thrower"


def _add_eval(sub) -> None:
    ev = sub.add_parser("eval", help="Monte Carlo catching over generated or recorded throws")
    _add_throw_source(ev, default_scenario=DEFAULT_SCENARIO)
    _add_controller(ev)
    ev.add_argument("--trace", type=_path, help="write each throw's simulated ball here (CSV)")
    ev.add_argument("--json", type=_path, help="write the summary and every throw's record here")
    ev.add_argument(
        "--jsonl",
        type=_path,
        help="stream each finished throw's record here as it finishes (JSON Lines), kept "
        "if the run stops; default with --json: beside it (X.json -> X.jsonl), removed "
        "once X.json is written",
    )
    ev.add_argument(
        "--resume",
        action="store_true",
        help="continue the campaign in --jsonl (or beside --json): skip the throws it "
        "holds; refused if it holds another campaign",
    )
    _add_report_flag(ev)
    _add_run(ev)
    _add_vision(ev)
    _add_camera_flags(ev)
    _add_joint_flags(ev)


def _eval(args: argparse.Namespace) -> None:
    from catchmap.evaluation.campaign import evaluate_many

    _checked_backend(args)
    _throw_source(args)
    if args.throws is None and args.scenario is None:
        args.scenario = DEFAULT_SCENARIO
    vision_config = _vision_config(args)
    joint_config = _joint_config(args)
    workers = _checked_counts(args)
    _check_file(args.json, "--json", stdout=True)
    stream_path, implicit = _stream_path(args)
    _check_trace(args)
    _check_folder(args.report, "--report", "report")
    _check_apart(
        {
            "--json": (args.json, False),
            "the stream": (stream_path, False),
            "--trace": (args.trace, False),
            "--report": (args.report, True),
        }
    )
    throws = _eval_throws(args)
    _check_mapping(args)
    stream = _eval_stream(args, stream_path, throws, vision_config)
    if args.trace is not None:
        from catchmap.files import claimed_folder

        claimed_folder(args.trace, "trace", "--trace")
    try:
        records, summary = evaluate_many(
            throws,
            args.profile,
            args.mapping,
            workers,
            progress=True,
            vision=args.vision,
            vision_config=vision_config,
            trace_dir=args.trace,
            backend=args.backend,
            address=args.address,
            stream=stream,
            controller=args.controller,
            joint_config=joint_config,
        )
    except KeyboardInterrupt:
        raise Interrupted(_interrupted(stream, len(throws))) from None
    source = args.throws or f"{args.scenario} family, seed {args.seed}"
    print(
        f"controller {args.controller}, profile {args.profile}, vision {args.vision}, "
        f"{len(throws)} throws ({source})"
    )
    print(summary.table())
    if args.json is not None or args.report is not None:
        _write_eval_json(args, summary, records, vision_config)
    if args.json is not None and implicit:
        stream.remove()


def _check_trace(args: argparse.Namespace) -> None:
    """Refuse a --trace folder catchmap may not fill, or one that holds the --throws read
    (its traces would replace the recordings)."""
    _check_folder(args.trace, "--trace", "trace")
    if args.trace is not None and args.throws is not None:
        trace, throws = args.trace.resolve(), args.throws.resolve()
        if trace == throws or trace in throws.parents:
            raise CatchmapError(
                f"--trace {args.trace} holds the --throws {args.throws}; its traces would "
                "replace them: give another folder"
            )


def _write_eval_json(args: argparse.Namespace, summary, records, vision_config) -> None:
    from catchmap.evaluation.record import json_ready, record_dict

    doc = {
        **summary.as_dict(),
        "controller": args.controller,
        **_source(args, vision_config),
        "backend": args.backend,
        "throws": [record_dict(r) for r in records],
    }
    if args.json is not None:
        write_json(args.json, json_ready(doc))
        _say_wrote(args.json)
    _maybe_report(args, json_ready(doc), _results_name(args, "eval"))
