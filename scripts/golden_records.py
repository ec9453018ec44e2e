"""Golden per-throw records: how a move of code into the core is checked (issue 30).

``record`` runs the screen throws (every generated family, stereo vision, the direct
controller and the intercept rival, development seed 31: docs/seeds.md; ``--screen
rivals``: the predictive baselines, ideal vision) and writes their
records, one JSON line each; ``check`` runs them again and compares throw by throw with a
recorded file (``--keep`` writes the new records too); ``compare`` compares two recorded
files without running. Every outcome (success, miss reason, catch kind, steps, the
catchability fields) must be the same and every float within ``--rtol``/``--atol``; each
difference is printed, and the exit status is 1 if there is one.

Run: python scripts/golden_records.py record before.jsonl
     python scripts/golden_records.py check before.jsonl --keep after.jsonl
     python scripts/golden_records.py compare before.jsonl after.jsonl --rtol 0 --atol 0
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

from catchmap.cli import main as catchmap

FAMILIES = ("paper", "wide", "spin", "gust", "deflect", "late", "lob", "thrower")
SEED = 31
# The screens: their vision and (controller, throws per family). `rivals`: the simple
# predict-then-plan baselines, whose flight prediction moved into the core.
SCREENS = {
    "default": ("stereo", (("direct", 25), ("intercept", 5))),
    "rivals": ("ideal", (("predictive", 6), ("predict-once", 6))),
}
# A record's fields that are outcomes: compared exactly.
OUTCOMES = (
    "name",
    "success",
    "reason",
    "catch_kind",
    "sim_steps",
    "held_fingers",
    "shake_passed",
    "catchable",
    "catchable_why",
    "matched_on_surface",
    "matched_why",
)


def run_screen(workers: int, families=FAMILIES, screen: str = "default") -> list[dict]:
    """Every screen throw's record, tagged with its controller and family."""
    vision, runs = SCREENS[screen]
    records = []
    with tempfile.TemporaryDirectory() as tmp:
        for controller, n in runs:
            for family in families:
                out = Path(tmp) / f"{controller}-{family}.jsonl"
                argv = ["eval", "--scenario", family, "--n", str(n), "--seed", str(SEED)]
                argv += ["--vision", vision, "--controller", controller]
                argv += ["--workers", str(workers), "--jsonl", str(out)]
                if catchmap(argv) not in (0, None):
                    sys.exit(f"golden_records: {' '.join(argv)} failed")
                for line in out.read_text().splitlines()[1:]:
                    record = json.loads(line)
                    records.append({"controller": controller, "family": family, **record})
    return sorted(records, key=lambda r: (r["controller"], r["family"], r["index"]))


def differences(old: dict, new: dict, rtol: float, atol: float) -> list[str]:
    """Where two records of one throw differ: outcomes exactly, floats within tolerance."""
    found = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if key in OUTCOMES or not _numeric(a) or not _numeric(b):
            if a != b:
                found.append(f"{key}: {a!r} -> {b!r}")
        elif not _close(a, b, rtol, atol):
            found.append(f"{key}: {a!r} -> {b!r}")
    return found


def _numeric(x) -> bool:
    if isinstance(x, list):
        return all(_numeric(v) for v in x)
    return isinstance(x, float | int) and not isinstance(x, bool)


def _close(a, b, rtol: float, atol: float) -> bool:
    if isinstance(a, list) or isinstance(b, list):
        same_shape = isinstance(a, list) and isinstance(b, list) and len(a) == len(b)
        return same_shape and all(_close(x, y, rtol, atol) for x, y in zip(a, b, strict=True))
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= atol + rtol * abs(a)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("record", "check", "compare"))
    parser.add_argument("path", type=Path, help="the recorded (golden) records")
    parser.add_argument("new", type=Path, nargs="?", help="compare: the other records")
    parser.add_argument("--keep", type=Path, help="check: also write the new records here")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--screen", choices=tuple(SCREENS), default="default")
    parser.add_argument("--rtol", type=float, default=1e-6, help="relative (default 1e-6)")
    parser.add_argument("--atol", type=float, default=1e-9, help="absolute (default 1e-9)")
    args = parser.parse_args()
    if args.action == "compare":
        sys.exit(_compare(_read(args.path), _read(args.new), args.rtol, args.atol))
    records = run_screen(args.workers, screen=args.screen)
    if args.action == "record" or args.keep:
        out = args.path if args.action == "record" else args.keep
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text("".join(json.dumps(r) + "\n" for r in records))
        print(f"{len(records)} records -> {out}")
    if args.action == "check":
        sys.exit(_compare(_read(args.path), records, args.rtol, args.atol))


def _compare(old: list[dict], new: list[dict], rtol: float, atol: float) -> int:
    """Print every throw whose records differ; 1 if one does."""
    golden = {(r["controller"], r["family"], r["index"]): r for r in old}
    changed = 0
    for record in new:
        key = (record["controller"], record["family"], record["index"])
        found = differences(golden.pop(key, {}), record, rtol, atol)
        if found:
            changed += 1
            print(f"{key[0]} {key[1]} {record['name']}:", "; ".join(found))
    for key in golden:
        changed += 1
        print(f"{key[0]} {key[1]} {key[2]}: missing")
    print(f"{len(new)} throws, {changed} differ (rtol {rtol:g}, atol {atol:g})")
    return 1 if changed else 0


def _read(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


if __name__ == "__main__":
    main()
