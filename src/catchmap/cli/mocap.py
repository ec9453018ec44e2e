"""`catchmap mocap`."""

from __future__ import annotations

import argparse

from catchmap.cli.flags import _path
from catchmap.errors import CatchmapError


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
