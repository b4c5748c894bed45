"""Experiment 7, higher-dimensional grasp spaces: BO against random search in 4-D and 6-D.

The paper searches two parameters. Here the same two methods search

* ``4d``: ``distance_m``, ``offset_m``, ``roll_rad``, ``spread_rad`` (the pose in the
  closing plane, the hand's roll about the approach and the Barrett hand's closure strategy,
  its finger spread);
* ``6d``: those and ``lateral_m`` and ``elevation_rad`` (the palm beside the centre line,
  the approach from above or below),

(``graspbo experiment highdim --dims A,B,...`` searches one space of the user's instead,
named by its dimension, e.g. ``3d``), each ``highdim_trials`` (100) trials on the noisy
objective of Table I (trial k of seed s draws its noise from ``noise_seed(s, k)``),
``highdim_seeds`` (20) seeds, on objects without a symmetry that would make roll, spread or
elevation redundant. The score is, as in
the BO-vs-random experiment, the noise-free quality of the incumbent after every trial.
There is no dense truth scan of a 4-D or 6-D space; the best of the 2-D truth map
(``distance_m``, ``offset_m``, the others at 0: a plane inside both spaces) is drawn as a
level either method can reach and may pass. BO runs with its defaults (above three
parameters the paper's isotropic kernel; ARD is the default up to three, see
``docs/optimizer.md``), and once more with the other kernel (``bo_ard`` or
``bo_isotropic``): that cut-off was chosen on Hartmann-6 at 40 trials, and these runs
measure it on the grasp spaces at 100.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from graspbo_optimizer.optimizer import BOConfig

from graspbo.experiments.comparison import (
    curve_matrix,
    picked_curve_matrix,
    summarise_curves,
    verdict,
)
from graspbo.experiments.curve_plots import Line, plot_curves_with_lines
from graspbo.experiments.curves import CurveRun, run_curves, save_curves
from graspbo.experiments.files import write_json
from graspbo.experiments.settings import NOISE, Plan
from graspbo.experiments.truth import load_truth

__all__ = ["HIGHDIM_DIR", "SPACES", "run_highdim"]

HIGHDIM_DIR = "highdim"
SPACES: dict[str, tuple[str, ...]] = dict(Plan().highdim_spaces)  # the experiment's own two


def other_kernel(dim: int) -> str:
    """The BO method with the kernel that the defaults do not use in ``dim`` parameters."""
    return "bo_isotropic" if BOConfig().uses_ard(dim) else "bo_ard"


def methods(dim: int) -> tuple[str, str, str]:
    return ("bo", other_kernel(dim), "random")


def run_highdim(out: Path, plan: Plan, command: str) -> dict[str, Any]:
    truth = load_truth(out, physics=plan.physics)["objects"]
    folder = out / HIGHDIM_DIR
    folder.mkdir(parents=True, exist_ok=True)
    spaces: dict[str, Any] = {}
    for name, parameters in plan.highdim_spaces:
        runs = [
            CurveRun(method, o, s, plan.highdim_trials, parameters, physics=plan.physics)
            for method in methods(len(parameters))
            for o in plan.highdim_objects
            for s in range(plan.highdim_seeds)
        ]
        curves = run_curves(runs, plan.processes)
        save_curves(folder / f"curves_{name}.npz", curves)
        spaces[name] = _summarise_space(name, parameters, curves, plan, truth, folder)
    record = {
        "command": command,
        "physics": plan.physics,
        "seeds": plan.highdim_seeds,
        "trials": plan.highdim_trials,
        "objects": list(plan.highdim_objects),
        "noise": vars(NOISE),
        "spaces": spaces,
    }
    write_json(folder / "highdim.json", record)
    return record


def _summary(C: np.ndarray) -> dict[str, Any]:
    """:func:`summarise_curves` and the median incumbent at the last trial (no truth scan of
    these spaces gives levels to count trials to)."""
    return {**summarise_curves(C), "final_median": float(np.median(C[:, -1]))}


def _summarise_space(
    name: str,
    parameters: tuple[str, ...],
    curves: dict[str, Any],
    plan: Plan,
    truth: dict[str, Any],
    folder: Path,
) -> dict[str, Any]:
    """Per object: each method's curve summary, BO's verdicts against random and against
    BO with the other kernel, and the figure."""
    panels: dict[str, dict[str, np.ndarray]] = {}
    objects: dict[str, Any] = {}
    names = methods(len(parameters))
    other = names[1]
    for o in plan.highdim_objects:
        C = {
            m: curve_matrix(curves[f"{m}/{o}"]["observed"], curves[f"{m}/{o}"]["noise_free"])
            for m in names
        }
        bo = curves[f"bo/{o}"]
        picked = picked_curve_matrix(bo["noise_free"], bo["posterior_pick"])
        panels[o] = C
        objects[o] = {
            **{m: _summary(C[m]) for m in names},
            "bo_posterior_mean": _summary(picked),
            "bo_vs_random": verdict(C["bo"], C["random"]),
            "bo_posterior_mean_vs_random": verdict(picked, C["random"]),
            "other_kernel_vs_bo": verdict(C[other], C["bo"]),
            "best_2d_map": float(truth[o]["max"]),
            "run_seconds": {m: float(curves[f"{m}/{o}"]["seconds"].mean()) for m in names},
        }
    lines: dict[str, list[Line]] = {
        o: [(objects[o]["best_2d_map"], "best of the 2-D map (others at 0)", "0.3", "--")]
        for o in panels
    }
    spans = {
        o: (
            objects[o]["best_2d_map"],
            max(objects[o]["best_2d_map"], *(float(C.mean(axis=0).max()) for C in p.values())),
        )
        for o, p in panels.items()
    }
    figure = f"{HIGHDIM_DIR}/bo_vs_random_{name}.png"
    plot_curves_with_lines(
        panels,
        lines,
        spans,
        folder.parent / figure,
        f"{name.upper()} ({', '.join(parameters)}): incumbent quality, mean ± sd over "
        f"{plan.highdim_seeds} seeds",
    )
    return {
        "parameters": list(parameters),
        "figure": figure,
        "kernel": "isotropic" if other == "bo_ard" else "ard",  # the defaults' kernel
        "other_kernel": other,
        "objects": objects,
    }
