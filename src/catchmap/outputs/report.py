"""`catchmap report`: one self-contained HTML page of a campaign (``eval``, ``compare`` or a
``compare`` study's ``--json``), with a replay of chosen throws.

``DIR/index.html`` holds the summary (the JSON's own numbers), plots as inline SVG (a
legend shows and hides each series; hovering a mark names it), the per-throw table (sorted
by a click on a column, filtered by outcome and reason) and, for the misses first and a
few catches, a replay: the throw flown again, its rendered frames (``DIR/assets``) played
with a scrubber beside its joint angles, torques and phase. The page refers to nothing on
a network: its script and style are inline, its frames are files beside it.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from catchmap.errors import CatchmapError

MAX_RESULTS_BYTES = 1 << 30
REPORT_FILES = ("index.html", "assets")


@dataclass(frozen=True)
class Group:
    """The records of one controller (at one point of a study)."""

    label: str
    controller: str
    point: str | None
    summary: dict
    records: list[dict]
    vision_config: dict | None = None


@dataclass(frozen=True)
class Results:
    """A campaign's JSON, read: its kind (``eval``, ``compare``, ``study``), its groups and
    what produced them (profile, vision, seed, the throws' family or file)."""

    kind: str
    groups: list[Group]
    meta: dict
    source: str


def load_results(path: Path) -> Results:
    """The JSON written by ``eval --json`` or ``compare --json``; anything else is a one-line
    error naming the file."""
    from catchmap.files import read_regular

    raw = read_regular(path, MAX_RESULTS_BYTES, CatchmapError)
    try:
        doc = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CatchmapError(
            f"{path} is not JSON ({exc}); give the --json of eval or compare"
        ) from None
    return results_of(doc, str(path))


def results_of(doc, source: str) -> Results:
    """A campaign's JSON document (as ``eval``/``compare`` write it) read; ``source``
    names it in errors and on the page."""
    if not isinstance(doc, dict):
        raise CatchmapError(f"{source} is not the --json of catchmap eval or compare")
    try:
        kind, groups = _groups(doc)
        for group in groups:
            for record in group.records:
                if not {"name", "success", "reason"} <= set(record):
                    raise KeyError("name or outcome of a throw")
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise CatchmapError(
            f"{source} is not the --json of catchmap eval or compare (no {exc}); give one"
        ) from None
    if not groups or not any(g.records for g in groups):
        raise CatchmapError(f"{source} holds no throws; give the --json of a campaign that ran")
    keys = ("profile", "vision", "vision_config", "seed", "scenario", "throws_path", "mapping")
    meta = {key: doc.get(key) for key in keys} | {"axis": doc.get("axis")}
    return Results(kind, groups, meta, source)


def _groups(doc: dict) -> tuple[str, list[Group]]:
    if "points" in doc:
        groups = []
        for point in doc["points"]:
            value = point["value"]
            label = value if doc.get("axis") == "family" else f"{doc['axis']} {value:g}"
            groups += _compared(point, str(label), point.get("vision_config"))
        return "study", groups
    if "controllers" in doc:
        return "compare", _compared(doc, None)
    name = doc.get("controller") or "direct"
    summary = {k: v for k, v in doc.items() if k != "throws"}
    summary["success_rate"] = float(summary["success_rate"])
    return "eval", [Group(name, name, None, summary, list(doc["throws"]))]


def _compared(doc: dict, point: str | None, vision_config=None) -> list[Group]:
    return [
        Group(
            name if point is None else f"{point} · {name}",
            name,
            point,
            summary,
            [throw[name] for throw in doc["throws"]],
            vision_config,
        )
        for name, summary in doc["controllers"].items()
    ]


def throws_of(results: Results, group: Group) -> dict:
    """The throws a group flew, by name (regenerated from the family and seed, or read from
    the throw files), or {} where the JSON does not say which they were."""
    meta = results.meta
    if meta.get("throws_path"):
        from catchmap.ball.throw_file import read_throws

        path = Path(meta["throws_path"])
        return {t.name: t for t in read_throws(path)} if path.exists() else {}
    if meta.get("seed") is None:
        return {}
    family, seen = meta.get("scenario") or "paper", None
    if meta.get("axis") == "family":
        family = group.point
    elif meta.get("axis") == "distance":
        family, seen = "late", float(group.point.split()[-1])
    return _generated(family, seen, len(group.records), meta["seed"])


@functools.lru_cache(maxsize=8)
def _generated(family: str, seen_m: float | None, n: int, seed: int) -> dict:
    """A family's throws by name (the controllers of a point share them): ``seen_m``, the
    late family first seen exactly that far from the shoulder."""
    from dataclasses import replace

    from catchmap.ball.scenarios import SCENARIOS, generate_throws

    scenario = SCENARIOS[family]
    if seen_m is not None:
        scenario = replace(scenario, visible_within_m=(seen_m, seen_m))
    return {t.name: t for t in generate_throws(n, seed=seed, scenario=scenario)}


def write_report(
    results: Results,
    out: Path,
    replays: int = 6,
    workers_note: str = "",
) -> Path:
    """``out/index.html`` and its assets, replacing ``out`` whole (nothing half-written);
    returns the page's path."""
    from catchmap.files import replaced_folder, write_atomic
    from catchmap.outputs.report_page import page

    with replaced_folder(out, lambda p: p.name in REPORT_FILES) as folder:
        assets = folder / "assets"
        assets.mkdir()
        shown = _replays(results, replays, assets)
        write_atomic(folder / "index.html", page(results, shown, workers_note).encode())
    return out / "index.html"


def chosen_throws(results: Results, count: int) -> list[tuple[Group, dict]]:
    """The throws to replay, ``count`` in all: misses first (one of each group and reason
    before a second of any), then catches (a third of ``count``), then more misses."""
    misses, catches = [], []
    for group in results.groups:
        seen = set()
        for record in group.records:
            if record["success"]:
                catches.append((group, record))
            elif record["reason"] not in ("unreachable", "error"):
                first = (group.label, record["reason"]) not in seen
                seen.add((group.label, record["reason"]))
                misses.append((0 if first else 1, group, record))
    ordered = [(g, r) for _, g, r in sorted(misses, key=lambda m: m[0])]
    first = ordered[: count - count // 3]  # a third of the replays are kept for catches
    picked = first + catches[: count - len(first)]
    return picked + ordered[len(first) : len(first) + count - len(picked)]


def _replays(results: Results, count: int, assets: Path) -> list:
    from catchmap.evaluation.episode import build_rig
    from catchmap.outputs.replay import fly_again
    from catchmap.perception.stereo import VisionConfig

    meta, shown, rigs, throws = results.meta, [], {}, {}
    for k, (group, record) in enumerate(chosen_throws(results, count)):
        if group.label not in throws:
            throws[group.label] = throws_of(results, group)
        throw = throws[group.label].get(record["name"])
        if throw is None:
            continue
        config = group.vision_config or meta.get("vision_config")
        key = (group.controller, json.dumps(config, sort_keys=True))
        if key not in rigs:
            rigs[key] = build_rig(
                meta.get("profile") or "highspeed",
                mapping_path=meta.get("mapping"),
                controller_name=group.controller,
                vision=meta.get("vision") or "ideal",
                vision_config=None if config is None else VisionConfig(**config),
            )
        replay = fly_again(throw, rigs[key], group.label, assets, f"replay{k}")
        shown.append((replay, record))
    return shown


def catch_points(results: Results, group: Group) -> list[tuple[np.ndarray, dict]]:
    """Where each throw's true flight first reaches the catching surface (the sphere about
    the shoulder the hand meets the ball on), with its record; throws that never reach it
    or are not known are left out."""
    from catchmap.arm.robot import Robot
    from catchmap.ball.scenarios import catch_surface_point
    from catchmap.mapping.learned import load_default_mapping, load_mapping

    throws = throws_of(results, group)
    if not throws:
        return []
    robot = Robot(results.meta.get("profile") or "highspeed")
    shoulder = robot.shoulder_position()
    # The surface is the mapping's: its elbow at q_α (the run's mapping file, else the
    # shipped one), not the angle the families were aimed with.
    path = results.meta.get("mapping")
    q_alpha = (load_mapping(path, robot) if path else load_default_mapping(robot)).spec.q_alpha
    radius = float(
        np.linalg.norm(catch_surface_point(robot, np.zeros(1), np.zeros(1), q_alpha)[0] - shoulder)
    )
    points = []
    for record in group.records:
        throw = throws.get(record["name"])
        if throw is None:
            continue
        inside = np.linalg.norm(np.asarray(throw.p_world) - shoulder, axis=1) <= radius
        if inside.any():
            points.append((np.asarray(throw.p_world)[int(np.argmax(inside))], record))
    return points


ATLAS_CLASSES = (
    "catchable, caught",
    "catchable, missed",
    "not catchable, caught",
    "not catchable, missed",
)


def atlas_points(results: Results, group: Group) -> list[tuple[float, float, int, str]]:
    """The feasibility atlas of a group: per analysed throw, (distance from the shoulder
    at which the ball is first seen [m], time left to the catching surface [ms], class in
    :data:`ATLAS_CLASSES`, label); throws never reaching the surface are left out."""
    from catchmap.arm.robot import Robot

    throws = throws_of(results, group)
    if not throws:
        return []
    shoulder = Robot(results.meta.get("profile") or "highspeed").shoulder_position()
    points = []
    for record in group.records:
        throw, left = throws.get(record["name"]), record.get("time_left_s")
        if throw is None or record.get("catchable") is None or left is None:
            continue
        seen = float(np.linalg.norm(np.asarray(throw.p_world)[0] - shoulder))
        k = (0 if record["success"] else 1) + (0 if record["catchable"] else 2)
        why = record.get("catchable_why") or "catchable"
        points.append((seen, 1e3 * left, k, f"{record['name']}: {ATLAS_CLASSES[k]} ({why})"))
    return points
