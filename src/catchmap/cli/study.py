"""Comparisons of `catchmap compare`: one set of throws, or the points of a `--sweep`."""

from __future__ import annotations

import argparse

from catchmap.cli.campaign import _campaign
from catchmap.cli.common import (
    _eval_throws,
    _joint_config,
    _maybe_report,
    _results_name,
    _say_wrote,
    _source,
)
from catchmap.errors import Interrupted
from catchmap.files import make_folder, write_atomic, write_json


def _study_points(args: argparse.Namespace) -> list[argparse.Namespace]:
    """The compare's points: ``args`` itself, or one copy per family of --families or per
    value of --sweep (``point`` set), each checked before anything runs."""
    from catchmap.evaluation.study import plan_study

    points = plan_study(args.families, args.sweep, vars(args))
    if points is None:
        return [args]
    return [
        argparse.Namespace(**{**vars(args), **p.changes, "point": (p.axis, p.value)})
        for p in points
    ]


def _point_throws(point: argparse.Namespace) -> list:
    """A point's throws: its family's, or the late family first seen at the swept
    distance."""
    from catchmap.evaluation.study import distance_throws

    axis, value = point.point
    if axis != "distance":
        return _eval_throws(point)
    return distance_throws(value, 100 if point.n is None else point.n, point.seed)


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
        from dataclasses import asdict

        for entry, point, config in zip(doc["points"], points, vision_configs, strict=True):
            entry["vision_config"] = vars(config) if args.vision != "ideal" else None
            entry["joint_config"] = asdict(_joint_config(point))
        doc = json_ready(doc)
        if args.json is not None:
            write_json(args.json, doc)
            _say_wrote(args.json)
        _maybe_report(args, doc, _results_name(args, "compare"))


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
            joint_config=_joint_config(args),
        )
    except KeyboardInterrupt:
        kept = "nothing was kept" if streams is None else f"finished throws are in {out}"
        raise Interrupted(f"interrupted: {kept}; rerun with --out and --resume") from None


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
            _say_wrote(args.json)
        _maybe_report(args, doc, _results_name(args, "compare"))
