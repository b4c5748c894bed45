"""``graspbo experiment holding``: does the quality predict holding, and are the maxima knife
edges?

On one ``holding_grid`` x ``holding_grid`` map of the 2-D grasp space per object, the same
grasps are closed three ways:

* ``kinematic``: OpenRAVE's grasper, the object welded (the paper's quality);
* ``robust``: the kinematic quality's mean over ``holding_executions`` executions with the
  paper line's pose noise (2 mm, 0.02 rad per axis; the same errors at every point);
* ``dynamic``: the hand closing on the free object (``physics=dynamic``), then the
  lift-and-shake test, whose outcome (held or not) is the label.

For each of the three qualities, the ROC AUC with which it predicts a held grasp (the
probability that a held grasp outranks a dropped one; 0.5 is chance), over the grasps whose
dynamic closing came to an end (a failed one has no label). And for the kinematic and the
dynamic map, how wide the maximum is: the share of the map within 5 % of its maximum Q*,
and the median of Q*'s eight neighbours over Q* (1: a plateau; small: a single-cell spike).

``holding/<object>.npz`` keeps the maps, ``holding/holding.json`` the figures.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from graspbo_common.objects import OBJECT_NAMES

from graspbo.experiments.files import write_json

__all__ = ["auc", "peak_width", "run_holding"]

HOLDING_DIR = "holding"
POSITION_M = 0.002
ROTATION_RAD = 0.02


def auc(score: np.ndarray, held: np.ndarray) -> float | None:
    """ROC AUC of ``score`` for the label ``held`` (1/0; NaN entries left out), ties counted
    half (the Mann-Whitney statistic); None when one class is empty."""
    from scipy.stats import rankdata

    valid = np.isfinite(held) & np.isfinite(score)
    s, y = score[valid], held[valid] > 0.5
    positives, negatives = int(y.sum()), int((~y).sum())
    if positives == 0 or negatives == 0:
        return None
    ranks = rankdata(s)
    u = float(ranks[y].sum()) - positives * (positives + 1) / 2
    return u / (positives * negatives)


def peak_width(quality: np.ndarray) -> dict[str, float]:
    """Q*, the share of the map within 5 % of it, and its neighbours' median over it."""
    q = np.where(np.isfinite(quality), quality, -np.inf)
    best = float(q.max())
    i, j = (int(v) for v in np.unravel_index(int(np.argmax(q)), q.shape))
    # A neighbour whose closing failed (NaN) has no value to compare.
    around = [
        q[a, b]
        for a in range(max(0, i - 1), min(q.shape[0], i + 2))
        for b in range(max(0, j - 1), min(q.shape[1], j + 2))
        if (a, b) != (i, j) and np.isfinite(q[a, b])
    ]
    return {
        "max": best,
        "within_5_fraction": float(np.mean(q >= best - 0.05 * abs(best))),
        "neighbour_median_share": float(np.median(around)) / best if best > 0 and around else 0.0,
    }


def _object_figures(name: str, grid: int, executions: int, workers: int, out: Path) -> dict:
    from graspbo_worker.scan import RobustSettings, scan

    noise = RobustSettings(executions, POSITION_M, ROTATION_RAD, seed=0)
    kinematic = scan(name, grid, 2, workers, robust=noise, physics="kinematic")
    dynamic = scan(name, grid, 2, workers, physics="dynamic", lift_test=True)
    assert kinematic.robust is not None and dynamic.held is not None
    held = dynamic.held
    np.savez_compressed(
        out / f"{name}.npz",
        axis_distance_m=kinematic.axes[0],
        axis_offset_m=kinematic.axes[1],
        kinematic=kinematic.quality,
        robust=kinematic.robust.mean,
        dynamic=dynamic.quality,
        held=held,
    )
    return {
        "grasps": int(held.size),
        "failed": int(np.isnan(held).sum()),
        "held_fraction": float(np.nanmean(held)),
        "auc": {
            "kinematic": auc(kinematic.quality, held),
            "dynamic": auc(dynamic.quality, held),
            "robust": auc(kinematic.robust.mean, held),
        },
        "peak": {
            "kinematic": peak_width(kinematic.quality),
            "dynamic": peak_width(dynamic.quality),
        },
        "seconds": {"kinematic": kinematic.seconds, "dynamic": dynamic.seconds},
    }


def run_holding(out: Path, plan: Any, command: str) -> dict[str, Any]:
    folder = out / HOLDING_DIR
    folder.mkdir(parents=True, exist_ok=True)
    grid, executions = plan.holding_grid, plan.holding_executions
    objects = {}
    for name in OBJECT_NAMES:
        objects[name] = _object_figures(name, grid, executions, plan.processes, folder)
        figures = objects[name]
        print(
            f"holding {name}: held {figures['held_fraction']:.2f}, AUC kinematic "
            f"{figures['auc']['kinematic']}, dynamic {figures['auc']['dynamic']}, robust "
            f"{figures['auc']['robust']}",
            flush=True,
        )
    record = {
        "command": command,
        "grid": grid,
        "robust_executions": executions,
        "robust_noise": {"position_m": POSITION_M, "rotation_rad": ROTATION_RAD},
        "objects": objects,
    }
    write_json(folder / "holding.json", record)
    return record
