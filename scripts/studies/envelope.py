"""The catchability envelope per family: how many throws this arm could catch at all.

For each family's first N throws of a seed, :func:`catchmap.evaluation.envelope.catchability`
on the true flight (no simulation): the share the bound calls catchable (some controller of
this arm and hand might catch it) and why the others are ruled out; the share whose
velocity-matched catch on the direct mapping's surface is open, and what closes the others.
Prints a Markdown table.

Run: python scripts/studies/envelope.py [--n N] [--seed S] [--families F1,F2,...]
"""

import argparse
from collections import Counter

from catchmap.arm.robot import Q_READY
from catchmap.ball.scenarios import SCENARIOS, generate_throws
from catchmap.evaluation.envelope import catchability
from catchmap.evaluation.episode import build_rig


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=200)
    parser.add_argument("--seed", type=int, default=4242)
    parser.add_argument("--families", default=",".join(SCENARIOS))
    args = parser.parse_args()
    rig = build_rig(vision="ideal")
    print(
        "| family | throws | catchable (the bound) | ruled out: why | "
        "matched on the surface | not: why |"
    )
    print("|---|---|---|---|---|---|")
    for family in args.families.split(","):
        throws = generate_throws(args.n, seed=args.seed, scenario=family)
        verdicts = [catchability(rig.mapping, t, Q_READY, rig.cage) for t in throws]
        able = sum(v.catchable for v in verdicts) / len(throws)
        matched = sum(v.matched_on_surface for v in verdicts) / len(throws)
        out = _counts(v.why for v in verdicts if not v.catchable)
        closed = _counts(_kind(v.matched_why) for v in verdicts if not v.matched_on_surface)
        print(f"| `{family}` | {len(throws)} | {able:.1%} | {out} | {matched:.1%} | {closed} |")


def _counts(reasons) -> str:
    return ", ".join(f"{k} {c}" for k, c in Counter(reasons).most_common()) or "–"


def _kind(why: str) -> str:
    """The reason without its numbers: 'reach too slow', 'beyond J2's limit', ..."""
    if why.startswith("reach takes"):
        return "reach too slow"
    if why.startswith("catch needs"):
        return "too fast for " + why.split()[2]
    if why.startswith("catch pose beyond"):
        return why.replace("catch pose ", "pose ")
    return why


if __name__ == "__main__":
    main()
