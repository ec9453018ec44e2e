"""The docs' tables (docs/catching.md) from the JSON files of scripts/studies/world_study.sh.

Run: python scripts/tables/world_table.py [study]
"""

import json
import sys
from pathlib import Path

FAMILIES = ("paper", "wide", "spin", "gust", "deflect", "late", "lob")
RATES = (1000, 500, 200, 100, 60, 30)


def _rate(doc) -> str:
    lo, hi = doc["success_ci95"]
    return f"{doc['success_rate']:.1%} ({lo:.1%}–{hi:.1%})"


def _misses(doc) -> str:
    reasons = sorted(doc["miss_reasons"].items(), key=lambda kv: -kv[1])
    return ", ".join(f"{k} {v}" for k, v in reasons) or "none"


def _mm(stats) -> str:
    if stats["median"] is None:
        return "–"
    return f"{stats['median'] * 1e3:.1f} / {stats['p95'] * 1e3:.1f}"


def main() -> None:
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else "study")
    print(
        "| family | n | ideal: caught (95% CI) | stereo: caught (95% CI) | stereo: estimate "
        "error at catch, median / p95 [mm] | misses, ideal | misses, stereo |"
    )
    print("|---|---|---|---|---|---|---|")
    for family in FAMILIES:
        ideal, stereo = (folder / f"{family}-{v}.json" for v in ("ideal", "stereo"))
        if not (ideal.exists() and stereo.exists()):
            continue
        a, b = json.loads(ideal.read_text()), json.loads(stereo.read_text())
        print(
            f"| `{family}` | {a['n']} | {_rate(a)} | {_rate(b)} | "
            f"{_mm(b['estimate_pos_error_m'])} | {_misses(a)} | {_misses(b)} |"
        )
    print()
    print("| family | " + " | ".join(f"{r} fps" for r in RATES) + " |")
    print("|---|" + "---|" * len(RATES))
    for family in ("paper", "deflect"):
        cells = []
        for rate in RATES:
            path = folder / f"fps-{family}-{rate}.json"
            cells.append(_rate(json.loads(path.read_text())) if path.exists() else "–")
        print(f"| `{family}` | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
