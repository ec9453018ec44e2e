"""A campaign's identity (what its stream is tied to) and its stream of finished throws."""

from __future__ import annotations

import argparse
from pathlib import Path

from catchmap.cli.checks import _check_file
from catchmap.errors import CatchmapError
from catchmap.files import is_stdout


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
