"""The `catchmap` command line: `catchmap demo`, `catchmap throws`, `catchmap scene`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from catchmap.errors import CatchmapError


def _parser() -> argparse.ArgumentParser:
    from catchmap.robot import DEFAULT_PROFILE, PROFILES

    parser = argparse.ArgumentParser(
        prog="catchmap",
        description="Robotic catching by a direct mapping from vision to joint commands.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="simulate and render the default scene and throw")
    demo.add_argument("--out", type=Path, default=Path("catchmap-demo"), help="output folder")
    demo.add_argument("--profile", choices=sorted(PROFILES), default=DEFAULT_PROFILE)
    demo.add_argument("--seed", type=int, default=0, help="seed of the throw")

    throws = sub.add_parser("throws", help="write seeded throws of the paper scenario as CSV")
    throws.add_argument("--n", type=int, default=10, help="number of throws")
    throws.add_argument("--seed", type=int, default=0)
    throws.add_argument("--out", type=Path, required=True, help="output folder")

    scene = sub.add_parser("scene", help="write the MuJoCo scene as MJCF XML")
    scene.add_argument("--profile", choices=sorted(PROFILES), default=DEFAULT_PROFILE)
    scene.add_argument("--out", type=Path, required=True, help="output .xml file")
    return parser


def _demo(args: argparse.Namespace) -> None:
    from catchmap.demo import run_demo

    print(run_demo(args.out, profile=args.profile, seed=args.seed).summary())


def _throws(args: argparse.Namespace) -> None:
    from tqdm import tqdm

    from catchmap.ball import generate_throws
    from catchmap.throw_file import write_throw

    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CatchmapError(f"cannot create output folder {args.out}: {exc.strerror}") from None
    throws = generate_throws(args.n, seed=args.seed)
    for throw in tqdm(throws, desc="writing throws", unit="throw"):
        write_throw(
            args.out / f"{throw.name}.csv",
            throw,
            comment=f"catchmap throws: paper scenario, seed {args.seed}",
        )
    print(f"wrote {len(throws)} throws to {args.out}")


def _scene(args: argparse.Namespace) -> None:
    from catchmap.files import write_atomic
    from catchmap.scene import build_spec

    spec = build_spec(args.profile)
    spec.compile()
    try:
        write_atomic(args.out, spec.to_xml())
    except OSError as exc:
        raise CatchmapError(f"cannot write {args.out}: {exc.strerror}") from None
    print(f"wrote {args.out}")


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (errors a user caused print one line)."""
    args = _parser().parse_args(argv)
    handlers = {"demo": _demo, "throws": _throws, "scene": _scene}
    try:
        handlers[args.command](args)
    except CatchmapError as exc:
        print(f"catchmap {args.command}: error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
