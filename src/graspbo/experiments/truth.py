"""Experiment 1, the ground truth: dense noise-free 2-D scans of the seven objects.

Each object's grasp space (``distance_m`` x ``offset_m``) is scanned on a regular grid by
the worker's :func:`graspbo_worker.scan.scan` on all cores. ``truth/<object>.npz`` holds the
grid, the quality map and the command that made it; ``truth/truth.json`` the maxima the
other experiments measure against:

* ``max``: the global maximum Q* (on every object it lies on the ``distance_m = 0`` column,
  where the palm touches the object at the start pose and adds a contact);
* ``max_palm_clear``: the maximum over ``distance_m > 0``, the best grasp whose palm starts
  clear of the object (reported beside Q* because the palm-touching column is 0.3 mm wide
  and no grasp commanded with 2 mm of pose noise lands on it reliably);
* the shares of the grid that are force closure, touch nothing, started in collision (and
  were backed off), and lie within 5 % and 20 % of Q*;
* ``approach``: the same shares for the ``approach`` procedure's scan of the same grid
  (OpenRAVE's free-flying hand; not saved as a map).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from graspbo_common.errors import GraspboError
from graspbo_common.grasping import DEFAULT_PHYSICS, LEGACY_PHYSICS
from graspbo_common.hands import DEFAULT_HAND

from graspbo.experiments.files import write_json
from graspbo.experiments.settings import Plan

__all__ = ["load_truth", "run_truth", "scan_command"]

TRUTH_DIR = "truth"
SMALL_GRID_POINTS = 2_000


def scan_command(object_name: str, grid: int, out: Path, plan: Plan) -> str:
    """The stand-alone command that makes the same scan."""
    command = (
        f"graspbo scan {plan.object_flags(object_name)} --dims 2 --grid {grid} "
        f"--out {out / TRUTH_DIR / object_name}.npz"
    )
    if plan.hand != DEFAULT_HAND:
        command += f" --hand {plan.hand}"
    return command if plan.physics == LEGACY_PHYSICS else f"{command} --physics {plan.physics}"


def shares(quality: np.ndarray, collision: np.ndarray, n_contacts: np.ndarray) -> dict[str, float]:
    """Shares of a quality map: force closure, no contact, start collision, near Q*; a point
    whose evaluation failed (NaN: a dynamic closing that did not come to rest) is in none of
    them but the failed share."""
    best = float(np.nanmax(quality))
    return {
        "force_closure_fraction": float(np.mean(quality > 0)),
        "no_contact_fraction": float(np.mean((n_contacts == 0) & np.isfinite(quality))),
        "collision_fraction": float(np.mean(collision)),
        "within_5_fraction": float(np.mean(quality >= best - 0.05 * abs(best))),
        "within_20_fraction": float(np.mean(quality >= best - 0.20 * abs(best))),
        "failed_fraction": float(np.mean(~np.isfinite(quality))),
    }


def neighbour_median_ratio(quality: np.ndarray, index: tuple[int, int]) -> float:
    """The median of the (up to) eight grid neighbours of ``index`` over its quality: 1 on a
    plateau, far below 1 at a single-cell spike (a failed neighbour is left out)."""
    i, j = index
    block = quality[max(0, i - 1) : i + 2, max(0, j - 1) : j + 2].astype(float).copy()
    block[min(i, 1), min(j, 1)] = np.nan
    return float(np.nanmedian(block) / quality[i, j])


def summarise_scan(distance_m: np.ndarray, offset_m: np.ndarray, quality: np.ndarray) -> dict:
    """Maxima, their grasps and the minimum of one 2-D quality map ``quality[i, j]`` (failed
    points, NaN, left out)."""

    def at(index: tuple[np.integer[Any] | int, ...]) -> dict[str, float]:
        return {"distance_m": float(distance_m[index[0]]), "offset_m": float(offset_m[index[1]])}

    best = np.unravel_index(int(np.nanargmax(quality)), quality.shape)
    clear = quality[1:] if distance_m[0] == 0 else quality
    shift = 1 if distance_m[0] == 0 else 0
    best_clear = np.unravel_index(int(np.nanargmax(clear)), clear.shape)
    return {
        "max": float(np.nanmax(quality)),
        "argmax": at(best),
        "min": float(np.nanmin(quality)),
        "max_palm_clear": float(np.nanmax(clear)),
        "argmax_palm_clear": at((best_clear[0] + shift, best_clear[1])),
        "max_neighbour_median_ratio": neighbour_median_ratio(quality, (int(best[0]), int(best[1]))),
    }


def _workers(grid: int) -> int:
    """All cores; one (in this process) for a grid too small to pay for spawning a pool."""
    return os.cpu_count() or 1 if grid * grid > SMALL_GRID_POINTS else 1


def run_truth(out: Path, plan: Plan, command: str) -> dict[str, Any]:
    from graspbo_common.progress import ProgressMeter
    from graspbo_worker.scan import plot_scan, scan

    folder = out / TRUTH_DIR
    folder.mkdir(parents=True, exist_ok=True)
    objects: dict[str, Any] = {}
    for name in plan.objects:
        target = plan.target(name)
        meter = ProgressMeter(plan.truth_grid**2, f"truth {name}", unit="grasps")
        result = scan(
            target, grid=plan.truth_grid, dims=2, workers=_workers(plan.truth_grid),
            hand=plan.hand, physics=plan.physics, progress=meter.update,
        )  # fmt: skip
        meter.close()
        npz = folder / f"{name}.npz"
        result.save(npz)
        # The worker's format plus the command, so the file says how it was made.
        with np.load(npz) as data:
            arrays = dict(data)
        np.savez_compressed(
            npz,
            **arrays,
            command=np.array(command),
            scan_command=np.array(scan_command(name, plan.truth_grid, out, plan)),
        )
        plot_scan(result, folder / f"{name}.png")
        summary = summarise_scan(result.axes[0], result.axes[1], result.quality)
        objects[name] = {
            **summary,
            **shares(result.quality, result.collision, result.n_contacts),
            "approach": _approach(target, plan),
            "seconds": result.seconds,
            "workers": result.workers,
            "npz": f"{TRUTH_DIR}/{name}.npz",
            "png": f"{TRUTH_DIR}/{name}.png",
            "scan_command": scan_command(name, plan.truth_grid, out, plan),
        }
    record = {
        "grid": plan.truth_grid,
        "hand": plan.hand,
        "physics": plan.physics,
        "command": command,
        "objects": objects,
    }
    write_json(folder / "truth.json", record)
    return record


def _approach(target: Any, plan: Plan) -> dict[str, Any] | None:
    """The shares of the ``approach`` procedure's scan of the same grid; None with the
    dynamic closing (it would double the experiment's hour; the approach is the paper's
    control of the kinematic grasper)."""
    from graspbo_worker.scan import scan

    if plan.physics != LEGACY_PHYSICS:
        return None
    approach = scan(
        target, grid=plan.truth_grid, dims=2, workers=_workers(plan.truth_grid),
        procedure="approach", hand=plan.hand,
    )  # fmt: skip
    return {
        "max": float(approach.quality.max()),
        **shares(approach.quality, approach.collision, approach.n_contacts),
        "seconds": approach.seconds,
    }


def load_truth(
    out: Path,
    hand: str = DEFAULT_HAND,
    objects: tuple[str, ...] = (),
    physics: str = DEFAULT_PHYSICS,
) -> dict[str, Any]:
    """``truth/truth.json``, checked to be the ground truth of ``hand`` on ``objects`` with
    the ``physics`` grasper."""
    path = out / TRUTH_DIR / "truth.json"
    flags = "" if hand == DEFAULT_HAND else f" --hand {hand}"
    if objects:
        flags += f" --objects {','.join(objects)}"
    if physics != DEFAULT_PHYSICS:
        flags += f" --physics {physics}"
    if not path.exists():
        raise GraspboError(
            f"{path} is missing: the experiments measure against the ground truth; "
            f"run `graspbo experiment truth{flags} --out {out}` first"
        )
    truth = json.loads(path.read_text())
    had = truth.get("hand", DEFAULT_HAND)
    closed_with = truth.get("physics", LEGACY_PHYSICS)
    missing = [o for o in objects if o not in truth["objects"]]
    if had != hand or missing or closed_with != physics:
        what = (
            f"the {had} hand"
            if had != hand
            else f"the {closed_with} grasper"
            if closed_with != physics
            else f"no {', '.join(missing)}"
        )
        raise GraspboError(
            f"{path} is the ground truth of {what}: expected the {hand} hand on "
            f"{', '.join(objects)} with the {physics} grasper; run "
            f"`graspbo experiment truth{flags} --out {out}` first"
        )
    return truth
