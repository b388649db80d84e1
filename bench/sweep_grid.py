"""Several ``pinbal sweep`` outputs in one figure, a panel each (``pinbal.study.sweep.draw_panel``),
in rows of ``--columns``: the docs' figures of a body's thresholds against the push's duration,
the loop's delay and the simulated mass, on both feet.

    python bench/sweep_grid.py FIGURE.png SWEEP_DIR [SWEEP_DIR ...] [--columns 3]

Each SWEEP_DIR holds the sweep.json that ``pinbal sweep --out SWEEP_DIR`` wrote.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from pinbal.study.sweep import draw_panel  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("figure", type=Path)
    parser.add_argument("sweeps", type=Path, nargs="+")
    parser.add_argument("--columns", type=int, default=3)
    args = parser.parse_args()
    rows = math.ceil(len(args.sweeps) / args.columns)
    figure, grid = plt.subplots(rows, args.columns, figsize=(5.0 * args.columns, 3.8 * rows), squeeze=False)
    for axes, folder in zip(grid.flat, args.sweeps):
        data = json.loads((folder / "sweep.json").read_text())
        draw_panel(axes, SimpleNamespace(**data["sweep"]), data["rows"])
    for axes in list(grid.flat)[len(args.sweeps):]:
        axes.set_visible(False)
    figure.tight_layout()
    figure.savefig(args.figure, dpi=100)
    print(f"written {args.figure}")


if __name__ == "__main__":
    main()
