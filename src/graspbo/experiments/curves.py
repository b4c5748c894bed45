"""In-process runs of search methods on the noisy grasp objective, on all cores.

A run is ``(method, object, seed)`` (and the hand, the paper's by default): the method makes
``n`` trials of a grasp space (the 2-D one of the paper unless the run names other
parameters);
trial k is evaluated by the simulator with the experiment noise drawn from
``noise_seed(seed, k)``, and its observed value, noise-free value and unit point are kept.
Runs go to ``processes`` spawned processes (PyBullet is not fork-safe), one simulator and
one BLAS thread each. ``curves.npz`` stores, per method and object, arrays of shape
``(seeds, n)``: ``<method>/<object>/observed``, ``.../noise_free`` (NaN: a failed trial),
``.../seeds``, the
trials' points in the unit box, ``.../unit`` ``(seeds, n, d)``, and ``.../posterior_pick``:
after each trial, the trial the posterior-mean rule would report (BO only; -1 elsewhere).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from graspbo_common.grasping import DEFAULT_PHYSICS
from graspbo_common.hands import DEFAULT_HAND
from graspbo_common.mesh_object import MeshObject
from graspbo_common.objects import grasp_space
from numpy.typing import NDArray

from graspbo.experiments.settings import NOISE, noise_seed
from graspbo.experiments.simulator_pool import map_runs, simulator

__all__ = ["CurveRun", "load_curves", "run_curves", "save_curves"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class CurveRun:
    method: str
    object_name: str
    seed: int
    n_trials: int
    parameters: tuple[str, ...] = ("distance_m", "offset_m")  # the grasp space's axes
    hand: str = DEFAULT_HAND
    mesh: MeshObject | None = None  # a user's mesh named object_name (--object-file)
    physics: str = DEFAULT_PHYSICS  # the grasper (a dynamic closing may fail: NaN, below)


def _run(run: CurveRun) -> tuple[CurveRun, Array, Array, Array, NDArray[np.int64], float]:
    from graspbo_worker.simulator import EvaluationError, PoseNoise

    from graspbo.experiments.searchers import search

    noise = PoseNoise(NOISE.position_m, NOISE.rotation_rad, NOISE.output)
    target = run.object_name if run.mesh is None else run.mesh
    space = grasp_space(target, list(run.parameters), hand=run.hand)
    observed: list[float] = []
    noise_free: list[float] = []
    units: list[Array] = []

    def f(params: Any) -> float:
        # A failed evaluation (a dynamic closing that did not come to rest) is NaN: a failed
        # trial, which the searchers do not learn from and the incumbent skips.
        k = len(observed)
        units.append(space.to_unit(dict(params)))
        try:
            outcome = simulator().evaluate(
                target, dict(params), noise=noise, seed=noise_seed(run.seed, k), hand=run.hand,
                physics=run.physics,
            )  # fmt: skip
        except EvaluationError:
            observed.append(np.nan)
            noise_free.append(np.nan)
            return np.nan
        clean = outcome.quality_noise_free
        observed.append(outcome.quality)
        noise_free.append(outcome.quality if clean is None else clean)
        return outcome.quality

    started = time.perf_counter()
    picks = search(run.method, f, space, run.n_trials, run.seed)
    seconds = time.perf_counter() - started
    if len(observed) != run.n_trials:
        raise RuntimeError(f"{run}: {len(observed)} trials were evaluated, expected {run.n_trials}")
    pick = np.full(run.n_trials, -1, dtype=np.int64) if picks is None else np.array(picks)
    return run, np.array(observed), np.array(noise_free), np.array(units), pick, seconds


# Slowest first, so that the last runs in the pool are short ones.
_COST = {
    "skopt_gp": 0,
    "optuna_gp": 1,
    "bo_ard": 2,
    "bo": 2,
    "bo_isotropic": 2,
    "optuna_tpe": 3,
    "random": 4,
}


def run_curves(runs: Sequence[CurveRun], processes: int) -> dict[str, Any]:
    """Every run's observed and noise-free values, grouped by ``method/object``."""
    ordered = sorted(runs, key=lambda r: (_COST.get(r.method, 0), r.object_name, r.seed))
    results = map_runs(_run, ordered, processes, what="runs")
    grouped: dict[str, Any] = {}
    for run, observed, noise_free, unit, pick, seconds in sorted(results, key=lambda r: r[0].seed):
        g = grouped.setdefault(
            f"{run.method}/{run.object_name}",
            {
                "seeds": [],
                "observed": [],
                "noise_free": [],
                "unit": [],
                "posterior_pick": [],
                "seconds": [],
            },
        )
        g["seeds"].append(run.seed)
        g["observed"].append(observed)
        g["noise_free"].append(noise_free)
        g["unit"].append(unit)
        g["posterior_pick"].append(pick)
        g["seconds"].append(seconds)
    return {
        key: {
            "seeds": np.array(g["seeds"]),
            "observed": np.vstack(g["observed"]),
            "noise_free": np.vstack(g["noise_free"]),
            "unit": np.stack(g["unit"]),
            "posterior_pick": np.vstack(g["posterior_pick"]),
            "seconds": np.array(g["seconds"]),
        }
        for key, g in grouped.items()
    }


def save_curves(path: Path, curves: dict[str, Any]) -> None:
    arrays = {f"{key}/{field}": value for key, g in curves.items() for field, value in g.items()}
    np.savez_compressed(path, **arrays)


def load_curves(path: Path) -> dict[str, Any]:
    curves: dict[str, Any] = {}
    with np.load(path) as data:
        for name in data.files:
            method, object_name, field = name.split("/")
            curves.setdefault(f"{method}/{object_name}", {})[field] = data[name]
    return curves
