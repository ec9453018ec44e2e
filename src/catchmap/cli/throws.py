"""`catchmap throws`."""

from __future__ import annotations

import argparse

from catchmap.cli.common import MAX_THROWS
from catchmap.cli.flags import _add_scenario, _path
from catchmap.errors import CatchmapError


def _add_throws(sub) -> None:
    throws = sub.add_parser("throws", help="write seeded throws of a family as CSV files")
    _add_scenario(throws)
    throws.add_argument("--n", type=int, default=10, help="number of throws")
    throws.add_argument("--seed", type=int, default=0)
    throws.add_argument("--out", type=_path, required=True, help="output folder")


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
