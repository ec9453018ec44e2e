"""`catchmap learn`."""

from __future__ import annotations

import argparse
from pathlib import Path

from catchmap.arm.profiles import DEFAULT_PROFILE, PROFILES
from catchmap.cli.checks import _check_file
from catchmap.cli.common import _say_wrote
from catchmap.cli.flags import _path
from catchmap.files import write_json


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
        _say_wrote(args.json)
