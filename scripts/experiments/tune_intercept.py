"""The intercept's two tuned settings, chosen as the fair-test rule asks (issue 28): the
relative speed at the catch its hand is taken to hold (``hold_speed_mps``) and the share of
the torque limits its plans may use (``plan_torque_share``; the rest is the servo's).

Every pair on the grid is tried on *training* throws (seed 1001); the two best there are
compared on *validation* throws (seed 2001), and the better there is chosen (a tie: the
lower speed, the stricter catch, then the lower share, the more left to the servo).
Neither seed is a headline seed, nor a development seed (7, 3001). Every pair tried and
every rate is printed, and written to ``--json``. The direct mapping had its own offline
budget (learning α*, the hand's lead screened on held-out throws); this is the rival's.

    python scripts/experiments/tune_intercept.py --n 20 --json docs/tuning/intercept.json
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
HOLD_SPEEDS = (1.5, 3.0, 5.0)
TORQUE_SHARES = (0.95, 0.98, 0.995)


def _register(hold: float, share: float) -> str:
    from catchmap.control.intercept import InterceptController

    name = f"intercept-hold{hold:g}-share{share:g}"
    register_controller(
        name,
        lambda robot, learned, config: InterceptController(
            robot, learned, config, hold_speed_mps=hold, plan_torque_share=share
        ),
    )
    return name


def success(hold: float, share: float, seed: int, n: int, workers: int) -> dict:
    """Success rate per family, and over them all, of the pair on ``seed``'s throws."""
    name, rates, caught, total = _register(hold, share), {}, 0, 0
    for family in FAMILIES:
        records, _ = evaluate_many(
            generate_throws(n, seed, family), workers=workers, controller=name
        )
        hits = sum(r.success for r in records)
        rates[family] = hits / len(records)
        caught, total = caught + hits, total + len(records)
    return {
        "hold_speed_mps": hold,
        "plan_torque_share": share,
        "seed": seed,
        "families": rates,
        "all": caught / total,
    }


def _order(row: dict) -> tuple:
    """Best first: the most caught, then the lower speed, then the lower share."""
    return (-row["all"], row["hold_speed_mps"], row["plan_torque_share"])


def _show(role: str, row: dict) -> None:
    print(
        f"{role:10s} hold {row['hold_speed_mps']:4g} m/s, share {row['plan_torque_share']:5g}:"
        f" {row['all']:.3f} {row['families']}",
        flush=True,
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=20, help="throws per family and seed")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", help="write every value tried and its rates here")
    args = parser.parse_args(argv)
    training = []
    for hold in HOLD_SPEEDS:
        for share in TORQUE_SHARES:
            training.append(success(hold, share, TRAINING_SEED, args.n, args.workers))
            _show("training", training[-1])
    best_two = sorted(training, key=_order)[:2]
    validation = []
    for row in best_two:
        pair = (row["hold_speed_mps"], row["plan_torque_share"])
        validation.append(success(*pair, VALIDATION_SEED, args.n, args.workers))
        _show("validation", validation[-1])
    chosen = min(validation, key=_order)
    print(
        f"chosen: hold_speed_mps = {chosen['hold_speed_mps']:g},"
        f" plan_torque_share = {chosen['plan_torque_share']:g}"
    )
    if args.json:
        doc = {"training": training, "validation": validation, "chosen": chosen}
        with open(args.json, "w") as out:
            json.dump(doc, out, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
