"""A picture of a few flights of every family: docs/families.png.

Run: python scripts/figures/plot_families.py [--out docs/families.png]
"""

import argparse
import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from catchmap.arm.robot import Q_READY, Robot
from catchmap.ball.scenarios import SCENARIOS, generate_throws
from catchmap.files import write_atomic


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", type=Path, default=Path("docs/families.png"))
    parser.add_argument("--n", type=int, default=6)
    args = parser.parse_args()
    robot = Robot()
    hand = robot.catch_position(Q_READY)
    fig, axes = plt.subplots(2, len(SCENARIOS), figsize=(3.2 * len(SCENARIOS), 6.2))
    for col, name in enumerate(SCENARIOS):
        for throw in generate_throws(args.n, seed=0, scenario=name, robot=robot):
            p = throw.p_world
            axes[0, col].plot(p[:, 0], p[:, 2], lw=1.2)
            axes[1, col].plot(p[:, 0], p[:, 1], lw=1.2)
            axes[0, col].plot(p[0, 0], p[0, 2], "k.", ms=4)
            if throw.deflection is not None:
                k = int(np.argmin(np.abs(throw.t_s - throw.deflection.t_s)))
                axes[0, col].plot(p[k, 0], p[k, 2], "rx", ms=5)
        axes[0, col].set_title(name)
        for row, (ylabel, y) in enumerate((("z [m]", 2), ("y [m]", 1))):
            ax = axes[row, col]
            ax.plot(0.0, 0.846 if y == 2 else 0.0, "ks", ms=6)  # the shoulder
            ax.plot(hand[0], hand[y], "g^", ms=6)  # the hand, ready
            ax.set(xlim=(-0.6, 3.6), xlabel="x [m]", ylabel=ylabel if col == 0 else None)
            ax.set_ylim((0.0, 2.4) if y == 2 else (-1.0, 1.0))
            ax.grid(alpha=0.3)
    fig.suptitle(
        "A few flights of each family (side view above, top view below; throws come from "
        "+x, the arm's shoulder ■, hand ▲; × a deflection; dots: where the ball is first seen)"
    )
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90)
    write_atomic(args.out, buffer.getvalue())
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
