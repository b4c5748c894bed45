"""How wide the best grasp of each ground-truth map is: issue 24's knife-edge criteria, read from
the saved maps of one or more results folders (a kinematic and a dynamic one side by side).

    uv run python bench/knife_edges.py results results/dynamic

Per object and folder: Q* and where it is, the share of the map within 5 % and 20 % of Q*, the
median of Q*'s eight neighbours over Q* (1: a plateau; far below 1: a single-cell spike), the
10th and 100th best cells, the force-closure share and the share of closings that failed (NaN
cells, left out of the rest). Issue 24's goal for the default maps: within 5 % >= 1 % and the
neighbour median >= 0.9.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from graspbo.experiments.truth import neighbour_median_ratio, shares


def rows(folder: Path) -> list[str]:
    truth = json.loads((folder / "truth" / "truth.json").read_text())
    physics = truth.get("physics", "kinematic")
    out = []
    for name, entry in truth["objects"].items():
        with np.load(folder / entry["npz"]) as data:
            quality = data["quality"].astype(float)
            share = shares(quality, data["collision"], data["n_contacts"])
            best = np.unravel_index(int(np.nanargmax(quality)), quality.shape)
            at = (data["axis_distance_m"][best[0]] * 1e3, data["axis_offset_m"][best[1]] * 1e3)
        ranked = np.sort(quality[np.isfinite(quality)])[::-1]
        ratio = neighbour_median_ratio(quality, (int(best[0]), int(best[1])))
        out.append(
            f"| {name} | {physics} | {ranked[0]:.4f} | ({at[0]:.1f}, {at[1]:.1f}) mm | "
            f"{100 * share['within_5_fraction']:.2f} % | {100 * share['within_20_fraction']:.2f} % "
            f"| {ratio:.2f} | {ranked[9]:.4f} | {ranked[99]:.4f} | "
            f"{100 * share['force_closure_fraction']:.1f} % | "
            f"{100 * share['failed_fraction']:.1f} % |"
        )
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path, help="results folders with truth/")
    args = parser.parse_args()
    print(
        "| object | grasper | Q* | at (distance, offset) | within 5 % | within 20 % | "
        "neighbours / Q* | 10th best | 100th best | force closure | failed |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    table = [row for folder in args.folders for row in rows(folder)]
    for row in sorted(table, key=lambda r: r.split("|")[1]):
        print(row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
