"""The `catchmap` command line: demo, eval, learn, figure2, mocap, throws, scene."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from catchmap.arm.profiles import DEFAULT_PROFILE, PROFILES
from catchmap.errors import CatchmapError, Interrupted
from catchmap.files import is_stdout, make_folder, write_atomic, write_json
from catchmap.perception.pipeline import VISION_MODES

MAX_THROWS = 1_000_000  # a campaign's generated throws; more is a study of several seeds


class _Parser(argparse.ArgumentParser):
    """argparse, with its refusals in one line (``catchmap eval: error: ...``), exit 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}; see {self.prog} --help\n")


def _path(text: str) -> Path:
    """A path flag's value; an empty one (which would name the current folder) refused."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path names no file; give a path")
    return Path(text)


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
    ):
        add(sub)
    return parser


def _add_vision(parser) -> None:
    parser.add_argument(
        "--vision",
        choices=VISION_MODES,
        default="stereo",
        help="what the controller sees (default: stereo cameras + estimator)",
    )


def _add_scenario(parser) -> None:
    from catchmap.ball.scenarios import SCENARIOS

    parser.add_argument(
        "--scenario",
        choices=list(SCENARIOS),
        help="family of generated throws (default: paper, the paper's throws)",
    )


def _add_demo(sub) -> None:
    demo = sub.add_parser("demo", help="catch a default throw in simulation, with plots")
    demo.add_argument("--out", type=_path, default=Path("catchmap-demo"), help="output folder")
    demo.add_argument("--profile", choices=sorted(PROFILES), default=DEFAULT_PROFILE)
    demo.add_argument("--seed", type=int, default=0, help="seed of the throw")
    _add_controller(demo)
    _add_vision(demo)


def _add_controller(parser) -> None:
    from catchmap.control.registry import CONTROLLERS

    parser.add_argument(
        "--controller",
        choices=list(CONTROLLERS),
        default="direct",
        help="the catching controller (default: direct, the learned direct mapping)",
    )


def _add_eval(sub) -> None:
    ev = sub.add_parser("eval", help="Monte Carlo catching over generated or recorded throws")
    _add_throw_source(ev)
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


def _add_compare(sub) -> None:
    cmp = sub.add_parser(
        "compare", help="the same throws through several controllers, side by side"
    )
    cmp.add_argument(
        "--controllers",
        default="direct,direct0,predictive,predict-once",
        help="comma-separated controller names (default: direct,direct0,predictive,predict-once)",
    )
    _add_throw_source(cmp)
    cmp.add_argument("--json", type=_path, help="write the comparison here (JSON)")
    cmp.add_argument(
        "--out",
        type=_path,
        help="folder for the table, the success plot and each controller's stream of "
        "finished throws (<controller>.jsonl, kept if the run stops)",
    )
    cmp.add_argument(
        "--resume",
        action="store_true",
        help="continue the streams in --out: skip the throws they hold",
    )
    study = cmp.add_mutually_exclusive_group()
    study.add_argument(
        "--families",
        help="comma-separated families, or 'all': each family's throws through every "
        "controller, in one card (card.md, families.png in --out)",
    )
    study.add_argument(
        "--sweep",
        help="AXIS=V1,V2,...: the same throws at each value of fps (camera rate [Hz]), "
        "latency (vision latency [s]) or distance (the late family first seen D m from "
        "the shoulder); one curve per controller (sweep-AXIS.png in --out)",
    )
    _add_report_flag(cmp)
    _add_run(cmp)
    _add_vision(cmp)
    _add_camera_flags(cmp)


def _add_report_flag(parser) -> None:
    parser.add_argument(
        "--report",
        type=_path,
        help="also write an HTML report of the results here (index.html, assets/)",
    )


def _add_report(sub) -> None:
    report = sub.add_parser("report", help="a self-contained HTML report of eval/compare --json")
    report.add_argument("results", type=_path, help="the --json of catchmap eval or compare")
    report.add_argument("--out", type=_path, required=True, help="the report's folder")
    report.add_argument(
        "--replays", type=int, default=6, help="throws replayed, misses first (default 6)"
    )


def _add_throw_source(parser) -> None:
    parser.add_argument("--n", type=int, help="number of generated throws (default 100)")
    parser.add_argument(
        "--seed", type=int, help="seed of the generated throws (default 2; not with --throws)"
    )
    parser.add_argument("--profile", choices=sorted(PROFILES), default=DEFAULT_PROFILE)
    parser.add_argument(
        "--throws", type=_path, help="throw file or folder instead of generated ones"
    )
    _add_scenario(parser)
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


def _add_mocap(sub) -> None:
    mocap = sub.add_parser("mocap", help="real recorded throws: flights from Qualisys TSV files")
    mocap.add_argument("paths", type=_path, nargs="+", help="Qualisys .tsv files")
    mocap.add_argument("--out", type=_path, required=True, help="output folder")
    mocap.add_argument(
        "--target",
        type=float,
        nargs=3,
        default=(0.6, 0.0, 1.1),
        metavar=("X", "Y", "Z"),
        help="world point the placed flights pass 0.15 s before their end [m]",
    )


def _add_throws(sub) -> None:
    throws = sub.add_parser("throws", help="write seeded throws of a family as CSV files")
    _add_scenario(throws)
    throws.add_argument("--n", type=int, default=10, help="number of throws")
    throws.add_argument("--seed", type=int, default=0)
    throws.add_argument("--out", type=_path, required=True, help="output folder")


def _add_learn(sub) -> None:
    learn = sub.add_parser("learn", help="learn the mapping's free coefficients (eq. 11)")
    learn.add_argument("--throws", type=_path, help="throw file or folder (default: generated)")
    learn.add_argument("--n", type=int, default=100, help="number of generated training throws")
    learn.add_argument("--seed", type=int, default=1, help="seed of the training throws")
    learn.add_argument("--heldout", type=int, default=200, help="held-out throws to report on")
    learn.add_argument("--profile", choices=sorted(PROFILES), default=DEFAULT_PROFILE)
    learn.add_argument("--degree", type=int, default=4, help="polynomial order N")
    learn.add_argument("--out", type=_path, default=Path("mapping.json"), help="mapping file")
    learn.add_argument("--json", type=_path, help="write the summary as JSON here")


def _add_figure2(sub) -> None:
    fig2 = sub.add_parser("figure2", help="reproduce Fig. 2: the elbow, optimized vs not")
    fig2.add_argument("--out", type=_path, default=Path("catchmap-figures"), help="output folder")
    fig2.add_argument("--profile", choices=sorted(PROFILES), default=DEFAULT_PROFILE)
    fig2.add_argument("--seed", type=int, default=0, help="seed of the throw")
    fig2.add_argument("--mapping", type=_path, help="mapping file (default: the shipped one)")


def _add_scene(sub) -> None:
    scene = sub.add_parser("scene", help="write the MuJoCo scene as MJCF XML")
    scene.add_argument("--profile", choices=sorted(PROFILES), default=DEFAULT_PROFILE)
    scene.add_argument("--out", type=_path, required=True, help="output .xml file")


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


def _throw_source(args: argparse.Namespace) -> None:
    """Check the flags that choose the throws, before any work: --scenario, --n and
    --seed mean nothing with --throws; --n is bounded; the default seed set (2)."""
    if args.throws is not None:
        for flag, value in (("--scenario", args.scenario), ("--n", args.n), ("--seed", args.seed)):
            if value is not None:
                raise CatchmapError(
                    f"{flag} is for generated throws; it means nothing with --throws"
                )
        return
    args.seed = 2 if args.seed is None else args.seed
    n = 100 if args.n is None else args.n
    if not 1 <= n <= MAX_THROWS:
        raise CatchmapError(
            f"--n must be in [1, {MAX_THROWS:,}], got {n}; split a larger study into seeds"
        )


def _eval_throws(args: argparse.Namespace) -> list:
    """The throws of `eval`: read from --throws, or generated by family and seed."""
    _throw_source(args)
    if args.throws is not None:
        from catchmap.ball.throw_file import read_throws

        return read_throws(args.throws)
    from catchmap.ball.scenarios import generate_throws

    n = 100 if args.n is None else args.n
    return generate_throws(n, seed=args.seed, scenario=args.scenario or "paper")


_VISION_FLAGS = {
    "pixel_noise": ("--pixel-noise", "pixel_noise", 0.0, 1.0),
    "latency": ("--latency", "latency_s", 0.0, 0.5),
    "fps": ("--fps", "rate_hz", 30.0, 1000.0),
    "clutter": ("--clutter", "clutter", 0.0, 0.99),
    "frame_loss": ("--frame-loss", "frame_loss", 0.0, 0.99),
}


def _vision_config(args: argparse.Namespace):
    """The cameras' settings from the flags, each checked: finite, in range, and given
    only where cameras are used."""
    import math

    from catchmap.perception.stereo import VisionConfig

    given = {key: getattr(args, key) for key in _VISION_FLAGS if getattr(args, key) is not None}
    if args.vision == "ideal" and (given or args.distractor):
        flags = ", ".join(_VISION_FLAGS[k][0] for k in given) or "--distractor"
        raise CatchmapError(f"{flags} set the cameras; they mean nothing with --vision ideal")
    fields = {}
    for key, value in given.items():
        flag, name, low, high = _VISION_FLAGS[key]
        if not (math.isfinite(value) and low <= value <= high):
            raise CatchmapError(f"{flag} must be a number in [{low:g}, {high:g}], got {value}")
        fields[name] = value
    return VisionConfig(**fields, distractor=args.distractor)


def _check_mapping(args: argparse.Namespace) -> None:
    """Refuse a --mapping file that is not this profile's before any work (or fork)."""
    if args.mapping is not None:
        from catchmap.arm.robot import Robot
        from catchmap.mapping.learned import load_mapping

        load_mapping(args.mapping, Robot(args.profile))


def _checked_backend(args: argparse.Namespace) -> None:
    """Refuse --address without Ray, Ray where it is not installed, and an address that is
    not HOST:PORT or where nothing answers (before any work: Ray itself retries for
    minutes)."""
    import importlib.util

    if args.address is not None and args.backend != "ray":
        raise CatchmapError("--address is a Ray cluster's; it means nothing without --backend ray")
    if args.backend == "ray" and importlib.util.find_spec("ray") is None:
        raise CatchmapError("--backend ray needs Ray: pip install 'catchmap[ray]'")
    if args.address is not None:
        from catchmap.evaluation.campaign import check_ray_address

        check_ray_address(args.address)


def _checked_counts(args: argparse.Namespace) -> int:
    """The worker count (at most the cores, with a note); refuse counts that make no sense.
    On a Ray cluster (--address) the cluster's CPUs bound it, not this machine's."""
    import os

    cores = os.cpu_count() or 1
    if args.workers < 0:
        raise CatchmapError(f"--workers must be 0 (all cores) or more, got {args.workers}")
    if args.backend == "ray" and args.address is not None:
        return args.workers
    if args.workers > cores:
        print(f"note: --workers {args.workers} capped at the {cores} cores of this machine")
    return min(args.workers, cores) if args.workers > 0 else cores


def _check_file(path: Path | None, flag: str, stdout: bool = False) -> None:
    """Refuse, before any work, an output file the policy of `catchmap.files` refuses
    (``-`` is standard output where ``stdout``)."""
    from catchmap.files import file_target, standard_output

    if stdout and is_stdout(path) and standard_output() is None:
        raise CatchmapError(f"{flag} -: standard output is closed; give a file")
    if path is None or (stdout and is_stdout(path)):
        return
    if is_stdout(path):
        raise CatchmapError(f"{flag} - (standard output) makes no sense here; give a file")
    file_target(path, flag)


IN_PLACE = ("compare", "trace")  # output folders filled in place (claimed_folder), not replaced


def _check_folder(path: Path | None, flag: str, kind: str) -> None:
    """Refuse, before any work, an output folder catchmap may not fill (`check_folder`)."""
    from catchmap.files import check_folder

    if path is not None:
        check_folder(path, kind, flag, whole=kind not in IN_PLACE)


def _check_apart(outputs: dict[str, tuple[Path | None, bool]]) -> None:
    """Refuse, before any work, outputs of one command that overlap: two that are one path,
    or one inside a folder that is replaced whole (``{flag: (path, replaced_whole)}``;
    ``-`` and None left out)."""
    given = [
        (flag, path, whole, path.resolve())
        for flag, (path, whole) in outputs.items()
        if path is not None and not is_stdout(path)
    ]
    for flag, path, whole, real in given:
        for other, other_path, _, other_real in given:
            inside = whole and real in other_real.parents
            if other != flag and (real == other_real or inside):
                where = "is" if real == other_real else "is inside"
                raise CatchmapError(
                    f"{other} {other_path} {where} {flag} {path}"
                    f"{', which is replaced whole' if inside else ''}; give them apart"
                )


def _throws_digest(throws: list) -> str:
    """A digest of the throws as read (names, times, positions, aims): a stream resumed
    after a throw file changed is another campaign's."""
    import hashlib

    import numpy as np

    digest = hashlib.sha256()
    for throw in throws:
        digest.update(throw.name.encode("utf-8", "surrogateescape") + b"\0")
        for array in (throw.t_s, throw.p_world, throw.p_aim):
            if array is not None:
                digest.update(np.ascontiguousarray(array, dtype=float).tobytes())
            digest.update(b"\1")
    return digest.hexdigest()


def _campaign(args: argparse.Namespace, throws: list, vision_config) -> dict:
    """What identifies an eval campaign: a stream resumed must have been written for it."""
    import hashlib

    generated = args.throws is None
    n = len(throws)
    mapping = None
    if args.mapping is not None:
        digest = hashlib.sha256(args.mapping.read_bytes()).hexdigest()
        mapping = {"path": str(args.mapping), "sha256": digest}
    campaign = {
        "throws": None if generated else str(args.throws),
        "throws_sha256": None if generated else _throws_digest(throws),
        "scenario": (args.scenario or "paper") if generated else None,
        "seed": args.seed if generated else None,
        "n": n,
        "profile": args.profile,
        "controller": args.controller,
        "mapping": mapping,
        "vision": args.vision,
        "vision_config": vars(vision_config) if args.vision != "ideal" else None,
    }
    point = getattr(args, "point", None)
    if point is not None and point[0] == "distance":
        campaign["first_seen_m"] = point[1]
    return campaign


def _stream_path(args: argparse.Namespace) -> tuple[Path | None, bool]:
    """The JSON Lines stream's path (--jsonl, else beside a --json file; None without
    either), and whether it is only a safeguard for --json (removed once that is written);
    checked before any work."""
    path, implicit = args.jsonl, args.jsonl is None and args.json is not None
    if implicit:
        path = None if is_stdout(args.json) else args.json.with_suffix(".jsonl")
    if path is None:
        if args.resume:
            raise CatchmapError(
                "--resume continues the throws streamed to --jsonl (or beside a --json file)"
            )
        return None, False
    _check_file(path, "--jsonl" if args.jsonl is not None else "--json's stream")
    if args.json is not None and not is_stdout(args.json):
        if path.resolve() == args.json.resolve():
            raise CatchmapError(f"--jsonl {path} is the --json file; give them different names")
    return path, implicit


def _eval_stream(args: argparse.Namespace, path: Path | None, throws: list, vision_config):
    """The stream of finished throws at ``path`` (None: not kept)."""
    from catchmap.evaluation.campaign import RecordStream

    if path is None:
        return None
    return RecordStream(path, _campaign(args, throws, vision_config), args.resume)


def _interrupted(stream, n: int) -> str:
    if stream is None:
        return "interrupted: nothing was kept; give --jsonl or --json to keep finished throws"
    if stream.count == 0:
        return "interrupted before any throw had finished: nothing to resume"
    return (
        f"interrupted: {stream.count} of {n} throws are kept in {stream.path}; "
        "rerun the same command with --resume to finish"
    )


def _eval(args: argparse.Namespace) -> None:
    from catchmap.evaluation.campaign import evaluate_many

    _checked_backend(args)
    _throw_source(args)
    vision_config = _vision_config(args)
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
        )
    except KeyboardInterrupt:
        raise Interrupted(_interrupted(stream, len(throws))) from None
    source = args.throws or f"{args.scenario or 'paper'} family, seed {args.seed}"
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
        print(f"wrote {args.json}")
    _maybe_report(args, json_ready(doc), _results_name(args, "eval"))


def _source(args: argparse.Namespace, vision_config) -> dict:
    """What a results JSON says of its throws and rig, enough to fly a throw again."""
    return {
        "profile": args.profile,
        "scenario": None if args.throws else (args.scenario or "paper"),
        "seed": None if args.throws else args.seed,
        "throws_path": None if args.throws is None else str(args.throws.resolve()),
        "mapping": None if args.mapping is None else str(args.mapping.resolve()),
        "vision": args.vision,
        "vision_config": vars(vision_config) if args.vision != "ideal" else None,
    }


def _results_name(args: argparse.Namespace, command: str):
    """What a report names as its source: the --json file, else the command."""
    return command if args.json is None or is_stdout(args.json) else args.json


def _maybe_report(args: argparse.Namespace, doc: dict, source) -> None:
    if getattr(args, "report", None) is None:
        return
    from catchmap.outputs.report import results_of, write_report

    page = write_report(results_of(doc, str(source)), args.report)
    print(f"wrote {page}")


def _report(args: argparse.Namespace) -> None:
    from catchmap.outputs.report import load_results, write_report

    if args.replays < 0:
        raise CatchmapError(f"--replays must be 0 or more, got {args.replays}")
    _check_folder(args.out, "--out", "report")
    results = load_results(args.results)
    print(f"wrote {write_report(results, args.out, args.replays)}")


def _compare_controllers(args: argparse.Namespace) -> list[str]:
    from catchmap.control.registry import CONTROLLERS

    names = [name.strip() for name in args.controllers.split(",") if name.strip()]
    unknown = [name for name in names if name not in CONTROLLERS]
    if unknown or len(set(names)) != len(names) or len(names) < 2:
        raise CatchmapError(
            f"--controllers must name at least two different controllers of "
            f"{', '.join(CONTROLLERS)}, got {args.controllers!r}"
        )
    return names


def _compare(args: argparse.Namespace) -> None:
    names = _compare_controllers(args)
    _checked_backend(args)
    _throw_source(args)
    points = _study_points(args)
    vision_configs = [_vision_config(point) for point in points]
    workers = _checked_counts(args)
    _check_file(args.json, "--json", stdout=True)
    _check_folder(args.out, "--out", "compare")
    _check_folder(args.report, "--report", "report")
    outputs = {"--json": (args.json, False), "--out": (args.out, False)}
    _check_apart({**outputs, "--report": (args.report, True)})
    if len(points) > 1 and args.out is not None and args.report is not None:
        if args.out.resolve() in args.report.resolve().parents:  # a point's folder, perhaps
            raise CatchmapError(
                f"--report {args.report} is inside --out {args.out}, which holds a folder "
                "per point of the study; give them apart"
            )
    if args.resume and args.out is None:
        raise CatchmapError("--resume continues the streams in --out; give --out")
    _check_mapping(args)
    if args.out is not None:
        from catchmap.files import claimed_folder

        claimed_folder(args.out, "compare", "--out")
    if len(points) == 1:
        throws = _eval_throws(args)
        comparison = _run_comparison(args, names, throws, vision_configs[0], workers, args.out)
        source = args.throws or f"{args.scenario or 'paper'} family, seed {args.seed}"
        title = f"{source}: {len(throws)} throws, vision {args.vision}"
        _write_comparison(args, comparison, title, vision_configs[0])
        return
    _compare_study(args, names, points, vision_configs, workers)


def _run_comparison(args, names, throws, vision_config, workers, out):
    """The throws through each of ``names``, streamed to ``out`` (None: not kept)."""
    from catchmap.evaluation.compare import compare_controllers

    streams = _compare_streams(args, names, throws, vision_config, out)
    try:
        return compare_controllers(
            throws,
            names,
            args.profile,
            args.mapping,
            workers,
            progress=True,
            vision=args.vision,
            vision_config=vision_config,
            backend=args.backend,
            address=args.address,
            streams=streams,
        )
    except KeyboardInterrupt:
        kept = "nothing was kept" if streams is None else f"finished throws are in {out}"
        raise Interrupted(f"interrupted: {kept}; rerun with --out and --resume") from None


def _study_points(args: argparse.Namespace) -> list[argparse.Namespace]:
    """The compare's points: ``args`` itself, or one copy per family of --families or per
    value of --sweep (``point_value`` set), each checked before anything runs."""
    from catchmap.ball.scenarios import SCENARIOS
    from catchmap.evaluation.study import parse_sweep

    if args.families is None and args.sweep is None:
        return [args]
    if args.throws is not None:
        raise CatchmapError("--families and --sweep generate their throws; drop --throws")
    if args.families is not None:
        if args.scenario is not None:
            raise CatchmapError("--families names the families; drop --scenario")
        given = [f.strip() for f in args.families.split(",") if f.strip()]
        families = list(SCENARIOS) if given == ["all"] else given
        unknown = [f for f in families if f not in SCENARIOS]
        if unknown or not families or len(set(families)) != len(families):
            raise CatchmapError(
                f"--families must name different families of {', '.join(SCENARIOS)} "
                f"(or all), got {args.families!r}"
            )
        return [_point(args, "family", f, scenario=f) for f in families]
    axis, values = parse_sweep(args.sweep)
    if axis in ("fps", "latency"):
        if args.vision == "ideal":
            raise CatchmapError(
                f"--sweep {axis} sets the cameras; it means nothing with --vision ideal"
            )
        if getattr(args, axis) is not None:
            raise CatchmapError(f"--sweep {axis} sets --{axis} at each point; drop --{axis}")
        return [_point(args, axis, v, **{axis: v}) for v in values]
    if args.scenario not in (None, "late"):
        raise CatchmapError("--sweep distance sweeps the late family; drop --scenario")
    return [_point(args, axis, v, scenario="late") for v in values]


def _point(args: argparse.Namespace, axis: str, value, **changes) -> argparse.Namespace:
    return argparse.Namespace(**{**vars(args), **changes, "point": (axis, value)})


def _point_throws(point: argparse.Namespace) -> list:
    """A point's throws: its family's, or the late family first seen at the swept
    distance (exactly that far from the shoulder)."""
    from dataclasses import replace

    from catchmap.ball.scenarios import SCENARIOS, generate_throws

    axis, value = point.point
    if axis != "distance":
        return _eval_throws(point)
    n = 100 if point.n is None else point.n
    late = replace(SCENARIOS["late"], visible_within_m=(value, value))
    return generate_throws(n, seed=point.seed, scenario=late)


def _compare_study(args, names, points, vision_configs, workers) -> None:
    """Each point's comparison (its table, plots and streams in --out/<point>), then the
    study: card.md or sweep-AXIS.md, its plot, and --json."""
    from catchmap.evaluation.record import json_ready
    from catchmap.evaluation.study import Study, plot_study, point_label

    comparisons = []
    for point, vision_config in zip(points, vision_configs, strict=True):
        axis, value = point.point
        label = point_label(axis, value)
        print(f"== {label}", flush=True)
        folder = None if args.out is None else args.out / label
        throws = _point_throws(point)
        comparison = _run_comparison(point, names, throws, vision_config, workers, folder)
        title = f"{label}: {len(throws)} throws, seed {args.seed}, vision {args.vision}"
        _write_comparison(
            argparse.Namespace(**{**vars(point), "out": folder, "json": None}),
            comparison,
            title,
            vision_config,
        )
        comparisons.append(comparison)
    axis = points[0].point[0]
    study = Study(axis, [p.point[1] for p in points], comparisons)
    stem = "card" if axis == "family" else f"sweep-{axis}"
    n = len(comparisons[0].records[names[0]])
    family = {"family": "", "distance": "late family, "}.get(
        axis, f"{args.scenario or 'paper'} family, "
    )
    title = f"{family}{n} throws per point, seed {args.seed}, vision {args.vision}"
    card = study.card()
    print(f"\n{card}")
    if args.out is not None:
        write_atomic(args.out / f"{stem}.md", (card + "\n").encode())
        plot_study(study, args.out / ("families.png" if axis == "family" else f"{stem}.png"), title)
        print(f"wrote {args.out / (stem + '.md')} and its plot there")
    if args.json is not None or args.report is not None:
        doc = {**study.as_dict(), **_source(args, vision_configs[0])}
        for point, config in zip(doc["points"], vision_configs, strict=True):
            point["vision_config"] = vars(config) if args.vision != "ideal" else None
        doc = json_ready(doc)
        if args.json is not None:
            write_json(args.json, doc)
            print(f"wrote {args.json}")
        _maybe_report(args, doc, _results_name(args, "compare"))


def _compare_streams(args, names: list[str], throws: list, vision_config, out):
    """Per controller, the stream of its finished throws in ``out`` (None: not kept)."""
    from catchmap.evaluation.campaign import RecordStream

    if out is None:
        return None
    make_folder(out)
    return {
        name: RecordStream(
            out / f"{name}.jsonl",
            _campaign(
                argparse.Namespace(**{**vars(args), "controller": name}), throws, vision_config
            ),
            args.resume,
        )
        for name in names
    }


def _write_comparison(args: argparse.Namespace, comparison, title: str, vision_config) -> None:
    from catchmap.evaluation.compare import plot_success, plot_torque
    from catchmap.evaluation.record import json_ready

    table = f"{title}\n\n{comparison.table()}"
    print(table)
    if args.out is not None:
        write_atomic(args.out / "table.txt", (table + "\n").encode())
        plot_success(comparison, args.out / "success.png", title)
        plot_torque(comparison, args.out / "torque.png", title)
        print(f"wrote {args.out / 'table.txt'}, success.png and torque.png there")
    if args.json is not None or getattr(args, "report", None) is not None:
        doc = json_ready({**comparison.as_dict(), **_source(args, vision_config)})
        if args.json is not None:
            write_json(args.json, doc)
            print(f"wrote {args.json}")
        _maybe_report(args, doc, _results_name(args, "compare"))


def _mocap(args: argparse.Namespace) -> None:
    """Flights of recordings, written to --out/raw and --out/placed, each folder replaced
    whole: a rerun leaves no stale flight, and a refusal writes nothing."""
    import numpy as np

    from catchmap.ball.mocap import flights_of, place_toward, prediction_errors, read_qualisys_tsv
    from catchmap.ball.throw_file import MAX_EXTENT_M, write_throw
    from catchmap.files import check_folder, claimed_folder, replaced_folder

    target = np.array(args.target)
    if not (np.all(np.isfinite(target)) and np.max(np.abs(target)) <= MAX_EXTENT_M):
        raise CatchmapError(
            f"--target must be a point within {MAX_EXTENT_M:g} m [m], got {args.target}"
        )
    check_folder(args.out, "mocap", "--out")
    folders = (args.out / "raw", args.out / "placed")
    for folder in folders:
        check_folder(folder, "throws", "--out")
    flights = []
    for path in args.paths:
        recording = read_qualisys_tsv(path)
        for note in recording.notes:
            print(f"note: {note}")
        found = flights_of(recording)
        print(f"{path}: {len(found)} flights")
        flights += found
    if not flights:
        raise CatchmapError("no ball flight found in the recordings; check the files")
    if len({f.name for f in flights}) < len(flights):
        raise CatchmapError("two recordings have the same file name; rename one")
    claimed_folder(args.out, "mocap", "--out")
    with (
        replaced_folder(folders[0], "throws", "--out") as raw,
        replaced_folder(folders[1], "throws", "--out") as placed,
    ):
        for flight in flights:
            write_throw(
                raw / f"{flight.name}.csv",
                flight,
                comment="motion capture, capture frame [m]; Project-DeepBlue-Juggling/Jugglebot",
            )
            placement = place_toward(flight, target)
            moved = placement.apply(flight)
            write_throw(
                placed / f"{moved.name}.csv",
                moved,
                comment=f"placed in the world frame: {placement.describe()}",
            )
    errors = prediction_errors(flights)
    if len(errors):
        print(
            f"estimator prediction 100 ms ahead on the real samples: median "
            f"{np.median(errors) * 1e3:.1f} mm, 95th pct {np.percentile(errors, 95) * 1e3:.1f} mm "
            f"({len(errors)} predictions)"
        )
    print(
        f"wrote {len(flights)} flights to {folders[0]} and, placed toward the arm, to {folders[1]}"
    )


def _throws(args: argparse.Namespace) -> None:
    """Generated throws written to --out, the folder replaced whole (no stale file)."""
    from tqdm import tqdm

    from catchmap.ball.scenarios import generate_throws
    from catchmap.ball.throw_file import write_throw
    from catchmap.files import check_folder, replaced_folder

    check_folder(args.out, "throws", "--out")
    if not 1 <= args.n <= MAX_THROWS:
        raise CatchmapError(f"--n must be in [1, {MAX_THROWS:,}], got {args.n}")
    scenario = args.scenario or "paper"
    throws = generate_throws(args.n, seed=args.seed, scenario=scenario)
    with replaced_folder(args.out, "throws", "--out") as out:
        for throw in tqdm(throws, desc="writing throws", unit="throw"):
            write_throw(
                out / f"{throw.name}.csv",
                throw,
                comment=f"catchmap throws: {scenario} family, seed {args.seed}",
            )
    print(f"wrote {len(throws)} throws to {args.out}")


def _learn(args: argparse.Namespace) -> None:

    from catchmap.learning.learn import LearnConfig, learn_mapping
    from catchmap.mapping.learned import save_mapping

    _check_file(args.out, "--out")
    _check_file(args.json, "--json", stdout=True)
    config = LearnConfig(  # its fields' ranges checked here, before any work
        profile=args.profile,
        n_train=args.n,
        seed=args.seed,
        n_heldout=args.heldout,
        degree=args.degree,
    )
    throws = None
    if args.throws is not None:
        from catchmap.ball.throw_file import read_throws

        throws = read_throws(args.throws)
    learned, summary = learn_mapping(config, train_throws=throws, progress=True)
    save_mapping(args.out, learned)
    train, solver = summary["train"], summary["solver"]
    verdict = "converged" if solver["converged"] else "NOT converged"
    print(
        f"learned α* for profile {args.profile} from {train['n']} throws in "
        f"{summary['seconds']:.1f} s: {verdict} ({solver['status']}, "
        f"{solver['iterations']} iterations)"
    )
    print(
        f"catch feasible (required joint speed within limits) for "
        f"{train['catch_feasible_fraction']:.0%} of the training throws; worst needs "
        f"{train['catch_speed_ratio_max']:.2f} of a speed limit"
    )
    for name in ("train", "heldout"):
        if name in summary:
            part = summary[name]
            print(
                f"{name}: {part['within_limits_fraction']:.1%} of {part['n']} throws within "
                f"all limits (unoptimized {part['within_limits_fraction_unoptimized']:.1%}), "
                f"cost ratio E*/E0 = {part['cost_ratio']:.3f}"
            )
    for line in train["excluded"]:
        print(f"not learned from (reported only): {line}")
    for line in summary["notes"]:
        print(f"note: {line}")
    print(f"wrote {args.out}")
    if args.json is not None:
        write_json(args.json, summary)
        print(f"wrote {args.json}")


def _figure2(args: argparse.Namespace) -> None:
    from catchmap.outputs.figures import figure2

    _check_folder(args.out, "--out", "figure2")
    if args.mapping is not None:
        _check_mapping(args)
    print(
        figure2(args.out, profile=args.profile, seed=args.seed, mapping_path=args.mapping).summary()
    )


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


def _check_environment() -> None:
    """Refuse, in one line, environment settings catchmap or MuJoCo cannot run with."""
    from catchmap.native import checked_cache_dir

    checked_cache_dir()
    try:
        import mujoco  # noqa: F401  (it reads MUJOCO_GL when first imported)
    except RuntimeError as exc:
        if "MUJOCO_GL" not in str(exc):
            raise
        raise CatchmapError(
            f"{exc}; unset MUJOCO_GL, or set it to egl or osmesa (offscreen) or glfw"
        ) from None


def _stdout_outputs(args: argparse.Namespace) -> bool:
    """Whether an output of this command is ``-``, standard output: what the command prints
    then goes to standard error, so that standard output holds that output alone."""
    return any(is_stdout(getattr(args, flag, None)) for flag in ("json", "out"))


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


def _one_line(exc: Exception) -> str:
    """An error's message on one line (a file name may hold a newline, a CR, U+2028)."""
    return " ".join(str(exc).splitlines())


if __name__ == "__main__":
    sys.exit(main())
