"""The catchability atlas of a benchmark card as one PNG: per family (columns) and controller
(rows), every throw at the distance from the shoulder where the ball was first seen and the
time it then had left to the catching surface, coloured by catchable × caught (issue 14).

    python scripts/figures/atlas_png.py rivals/card.json --controllers direct,predictive \
        --out docs/atlas.png

The card is the ``--json`` of ``catchmap compare --families ...``
(``scripts/studies/rivals_card.sh``); the throws are generated again from its seed, as the
HTML report does.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from catchmap.outputs.report import ATLAS_CLASSES, atlas_points, load_results

COLOURS = ("#1a9850", "#d73027", "#91bfdb", "#bdbdbd")
MARKERS = ("o", "x", "s", ".")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("card", type=Path, help="the --json of catchmap compare --families")
    parser.add_argument("--controllers", default="direct,predictive")
    parser.add_argument("--out", type=Path, default=Path("atlas.png"))
    args = parser.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    results = load_results(args.card)
    controllers = args.controllers.split(",")
    families = list(dict.fromkeys(g.point for g in results.groups))
    fig, axes = plt.subplots(
        len(controllers),
        len(families),
        figsize=(2.3 * len(families), 2.4 * len(controllers)),
        sharex=True,
        sharey=True,
        squeeze=False,
    )
    for group in results.groups:
        if group.controller not in controllers:
            continue
        ax = axes[controllers.index(group.controller), families.index(group.point)]
        points = atlas_points(results, group)
        for k, label in enumerate(ATLAS_CLASSES):
            mine = [(seen, left) for seen, left, c, _ in points if c == k]
            if mine:
                xs, ys = zip(*mine, strict=True)
                ax.scatter(xs, ys, s=9, c=COLOURS[k], marker=MARKERS[k], label=label)
        rate = group.summary.get("success_rate", float("nan"))
        ax.set_title(f"{group.point} · {group.controller}\n{rate:.1%} of {len(points)}", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("first seen from the shoulder [m]", fontsize=7)
    for ax in axes[:, 0]:
        ax.set_ylabel("time left [ms]", fontsize=7)
    handles, labels = [], []
    for ax in axes.ravel():
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
