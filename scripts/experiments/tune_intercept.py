"""The intercept's one tuned setting, chosen as the fair-test rule asks (issue 28): the
relative speed at the catch its hand is taken to hold (``hold_speed_mps``).

Each value is tried on *training* throws (seed 1001); the two best there are compared on
*validation* throws (seed 2001), and the better there is chosen (a tie: the lower speed,
the stricter catch). Neither seed is a headline seed, nor the development seed 7. Every
value tried and every rate is printed, and written to ``--json``. The direct mapping had
its own offline budget (learning α*, the hand's lead screened on held-out throws); this is
the rival's.

    python scripts/experiments/tune_intercept.py --n 20 --json tune-intercept.json
"""

from __future__ import annotations

import argparse
import json
import sys

from catchmap.ball.scenarios import generate_throws
from catchmap.control.registry import register_controller
from catchmap.evaluation.campaign import evaluate_many

TRAINING_SEED, VALIDATION_SEED = 1001, 2001
FAMILIES = ("paper", "late", "deflect")
HOLD_SPEEDS = (1.5, 3.0, 5.0, 8.0)


def _register(hold: float) -> str:
    from catchmap.control.intercept import InterceptController

    name = f"intercept-hold{hold:g}"
    register_controller(
        name,
        lambda robot, learned, config: InterceptController(
            robot, learned, config, hold_speed_mps=hold
        ),
    )
    return name


def success(hold: float, seed: int, n: int, workers: int) -> dict:
    """Success rate per family, and over them all, of ``hold`` on ``seed``'s throws."""
    name, rates, caught, total = _register(hold), {}, 0, 0
    for family in FAMILIES:
        records, _ = evaluate_many(
            generate_throws(n, seed, family), workers=workers, controller=name
        )
        hits = sum(r.success for r in records)
        rates[family] = hits / len(records)
        caught, total = caught + hits, total + len(records)
    return {"hold_speed_mps": hold, "seed": seed, "families": rates, "all": caught / total}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20, help="throws per family and seed")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", help="write every value tried and its rates here")
    args = parser.parse_args(argv)
    training = [success(h, TRAINING_SEED, args.n, args.workers) for h in HOLD_SPEEDS]
    for row in training:
        print(f"training   hold {row['hold_speed_mps']:4g} m/s: {row['all']:.3f} {row['families']}")
    best_two = sorted(training, key=lambda r: (-r["all"], r["hold_speed_mps"]))[:2]
    validation = [
        success(r["hold_speed_mps"], VALIDATION_SEED, args.n, args.workers) for r in best_two
    ]
    for row in validation:
        print(f"validation hold {row['hold_speed_mps']:4g} m/s: {row['all']:.3f} {row['families']}")
    chosen = min(validation, key=lambda r: (-r["all"], r["hold_speed_mps"]))
    print(f"chosen: hold_speed_mps = {chosen['hold_speed_mps']:g}")
    if args.json:
        doc = {"training": training, "validation": validation, "chosen": chosen}
        with open(args.json, "w") as out:
            json.dump(doc, out, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
