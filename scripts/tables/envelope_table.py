"""The catchability envelope per family: how many throws this arm could catch at all.

For each family's first N throws of a seed, :func:`catchmap.evaluation.envelope.catchability`
on the true flight (no simulation): the share catchable (velocity-matched at the catching
surface, reached time-optimally in the time left), why the others are not, and how many
of those an impact could still reach. Prints a Markdown table.

Run: python scripts/tables/envelope_table.py [--n N] [--seed S] [--families F1,F2,...]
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
    print("| family | throws | catchable | not: why (count) | of those, by impact |")
    print("|---|---|---|---|---|")
    for family in args.families.split(","):
        throws = generate_throws(args.n, seed=args.seed, scenario=family)
        verdicts = [catchability(rig.mapping, t, Q_READY) for t in throws]
        able = sum(v.catchable for v in verdicts)
        why = Counter(_kind(v.why) for v in verdicts if not v.catchable)
        impact = sum(bool(v.by_impact) for v in verdicts if not v.catchable)
        reasons = ", ".join(f"{k} {c}" for k, c in why.most_common()) or "–"
        print(f"| `{family}` | {len(throws)} | {able / len(throws):.1%} | {reasons} | {impact} |")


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
