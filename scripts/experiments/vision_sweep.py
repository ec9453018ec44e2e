"""Catching success against pixel noise and against vision latency (stereo vision).

Run: python scripts/experiments/vision_sweep.py [--n N] [--workers W]
"""

import argparse

from catchmap.ball.scenarios import generate_throws
from catchmap.evaluation.campaign import evaluate_many
from catchmap.perception.stereo import VisionConfig


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=60)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    throws = generate_throws(args.n, seed=args.seed)
    rows = [
        ("pixel noise", f"{noise:.2f}", VisionConfig(pixel_noise=noise))
        for noise in (0.05, 0.15, 0.30)
    ]
    rows += [
        ("latency", f"{lat * 1e3:.0f} ms", VisionConfig(latency_s=lat)) for lat in (0.010, 0.020)
    ]
    print(f"{'varied':<12} {'value':>7}  {'success (95% CI)':<26} estimate error at catch")
    for label, value, config in rows:
        _, s = evaluate_many(throws, workers=args.workers, vision="stereo", vision_config=config)
        lo, hi = s.success_ci95
        est = s.estimate_pos_error_m
        est_text = (
            "-"
            if est["median"] is None
            else (f"median {est['median'] * 1e3:.1f} mm, p95 {est['p95'] * 1e3:.1f} mm")
        )
        print(
            f"{label:<12} {value:>7}  {s.success_rate:6.1%} ({lo:.1%} - {hi:.1%}){'':<4} {est_text}"
        )


if __name__ == "__main__":
    main()
