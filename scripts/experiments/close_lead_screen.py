"""Success of the direct controller against the hand's closing lead, on held-out throws.

How ``ControllerConfig.close_lead_s`` was chosen (docs/catching.md, "A later hand"): each family's
throws of one seed (not the benchmark card's 4242), stereo vision at 1 kHz, strict catch,
the direct controller with each lead; prints caught / n and the misses per family and lead.

Run: python scripts/experiments/close_lead_screen.py --leads 0,0.01,0.015,0.02,0.025,0.03 \
         --families paper,gust,deflect,lob,wide --n 40 --seed 777 [--workers 2]
"""

import argparse
import multiprocessing as mp
from collections import Counter, defaultdict

_CACHE: dict = {}


def _one(task):
    from catchmap.ball.scenarios import SCENARIOS, generate_throws
    from catchmap.control.direct import ControllerConfig
    from catchmap.evaluation.episode import build_rig, run_throw

    lead, family, index, n, seed = task
    if ("rig", lead) not in _CACHE:
        _CACHE["rig", lead] = build_rig(vision="stereo", config=ControllerConfig(close_lead_s=lead))
    if ("throws", family) not in _CACHE:
        _CACHE["throws", family] = generate_throws(n, seed=seed, scenario=SCENARIOS[family])
    record = run_throw(_CACHE["throws", family][index], _CACHE["rig", lead])
    return lead, family, record.success, record.reason


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--leads", default="0,0.01,0.015,0.02,0.025,0.03")
    parser.add_argument("--families", default="paper,gust,deflect,lob,wide")
    parser.add_argument("--n", type=int, default=40)
    parser.add_argument("--seed", type=int, default=777)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    leads = [float(x) for x in args.leads.split(",")]
    families = args.families.split(",")
    tasks = [
        (lead, family, i, args.n, args.seed)
        for family in families
        for lead in leads
        for i in range(args.n)
    ]
    results = defaultdict(list)
    with mp.Pool(args.workers) as pool:
        for lead, family, success, reason in pool.imap_unordered(_one, tasks, chunksize=4):
            results[lead, family].append((success, reason))
    for family in families:
        for lead in leads:
            runs = results[lead, family]
            misses = Counter(reason for success, reason in runs if not success)
            caught = sum(success for success, _ in runs)
            print(f"{family:8s} lead {1e3 * lead:4.0f} ms: {caught}/{len(runs)}  {dict(misses)}")


if __name__ == "__main__":
    main()
