"""Failures the model learns from: the failure models side by side on objectives that fail.

    uv run python bench/failure_model.py --set tuning      # picks the default
    uv run python bench/failure_model.py --set reported    # the figures docs/optimizer.md gives

Each objective returns NaN (a failed trial) in a region of its box. ``tuning`` (seeds
100-119, the problems the default was chosen on): Branin failing for u_1 > 0.75 (one of its
three optima lost), six-hump camel failing for u_2 < 0.3, Hartmann-3 failing in a ball of
radius 0.2 a quarter of the box from its optimum; 40 trials. ``reported`` (seeds 0-19, never
used to choose): the flaky objective of issue 25 (fails for x > 0.7, 12 trials, seeds 0-9),
and the seven dynamic ground-truth maps of ``results/truth`` as objectives (the nearest cell:
its failed closings fail) with a stand-in failure region, the farthest 30 % of
``distance_m`` (an arm that cannot reach), 60 trials; then the same maps of the kinematic
control (no cell fails: the failure model must give the same trials as ``none``; 10 seeds).

Per problem and model: the median over seeds of failed trials, the median simple regret of
the best feasible value (synthetic) or the final incumbent over the best feasible cell
(maps), and on the maps the runs within 5 % of that cell. Runs go to ``--processes``
spawned processes.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from graspbo_common.space import Parameter, ParameterSpace
from graspbo_common.synthetic import SYNTHETIC
from graspbo_optimizer.optimizer import BOConfig, Optimizer

MODELS = ("none", "constrained", "pessimistic")
ROOT = Path(__file__).resolve().parent.parent
OBJECTS = ("sphere", "wine_glass", "cylinder", "mug", "cuboid", "rotated_cuboid", "star_prism")
REACH_SHARE = 0.7  # distance_m beyond this share of its range fails in the map problems


@dataclass(frozen=True)
class Problem:
    """An objective on the unit box: NaN where it fails; ``best`` its best feasible value."""

    name: str
    dim: int
    trials: int
    value: Callable[[np.ndarray], float]
    best: float
    worst: float


def _synthetic(name: str, fails: Callable[[np.ndarray], bool]) -> Problem:
    objective = SYNTHETIC[name]
    space = objective.space
    assert objective.optimum is not None

    def value(u: np.ndarray) -> float:
        return math.nan if fails(u) else objective.function(space.from_unit(u))

    return Problem(f"{name} ({_FAILS[name]})", space.dim, 40, value, objective.optimum, math.nan)


_HARTMANN3_HOLE = np.array([0.114614, 0.555649, 0.852547]) + np.array([0.25, 0.0, 0.0])
_FAILS = {
    "branin": "u1 > 0.75 fails",
    "six_hump_camel": "u2 < 0.3 fails",
    "hartmann3": "a ball of radius 0.2 fails",
}


def _flaky(u: np.ndarray) -> float:
    x = float(u[0])
    return math.nan if x > 0.7 else -((x - 0.65) ** 2) + 0.1 * math.sin(13 * x)


def _map_problem(folder: str, obj: str, reach: bool) -> Problem:
    data = np.load(ROOT / "results" / folder / f"{obj}.npz")
    q = np.array(data["quality"], dtype=float)
    n0, n1 = q.shape
    if reach:
        q[math.ceil(REACH_SHARE * (n0 - 1)) + 1 :, :] = math.nan  # axis 0: distance_m

    def value(u: np.ndarray) -> float:
        i, j = round(float(u[0]) * (n0 - 1)), round(float(u[1]) * (n1 - 1))
        return float(q[i, j])

    label = f"{obj} ({'dynamic, far 30 % fails' if reach else 'kinematic, none fails'})"
    return Problem(label, 2, 60, value, float(np.nanmax(q)), float(np.nanmin(q)))


def problems(which: str) -> list[tuple[Problem, range]]:
    if which == "tuning":
        seeds = range(100, 120)
        return [
            (_synthetic("branin", lambda u: bool(u[0] > 0.75)), seeds),
            (_synthetic("six_hump_camel", lambda u: bool(u[1] < 0.3)), seeds),
            (
                _synthetic("hartmann3", lambda u: bool(np.linalg.norm(u - _HARTMANN3_HOLE) < 0.2)),
                seeds,
            ),
        ]
    best = max(_flaky(np.array([x])) for x in np.linspace(0.0, 0.7, 70_001))
    flaky = Problem("flaky (x > 0.7 fails)", 1, 12, _flaky, best, -1.0)
    out = [(flaky, range(10))]
    out += [(_map_problem("truth", o, True), range(20)) for o in OBJECTS]
    out += [(_map_problem("kinematic/truth", o, False), range(10)) for o in OBJECTS]
    return out


def models_of(problem: Problem) -> tuple[str, ...]:
    # Where nothing fails every model is "none" by construction: one of them shows it.
    return ("none", "pessimistic") if "none fails" in problem.name else MODELS


def one_run(which: str, index: int, model: str, seed: int) -> tuple[int, float, list[float]]:
    """Failed trials, the best feasible value and the trials' points of one run."""
    problem, _ = problems(which)[index]
    space = ParameterSpace.of(Parameter(f"u{i}", 0.0, 1.0) for i in range(problem.dim))
    opt = Optimizer(space, "bo", seed, BOConfig(failure_model=model))  # type: ignore[arg-type]
    best, failed, points = -math.inf, 0, []
    for _ in range(problem.trials):
        trial = opt.ask()
        y = problem.value(trial.unit)
        points.extend(float(v) for v in trial.unit)
        if math.isnan(y):
            failed += 1
            opt.tell_failed(trial.trial, "in the failure region")
        else:
            best = max(best, y)
            opt.tell(trial.trial, y)
    return failed, best, points


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", choices=["tuning", "reported"], default="tuning")
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--only", default="", help="the problems whose name contains this")
    args = parser.parse_args()
    chosen = [(i, p, s) for i, (p, s) in enumerate(problems(args.set)) if args.only in p.name]
    jobs = [(i, m, s) for i, p, seeds in chosen for m in models_of(p) for s in seeds]
    with ProcessPoolExecutor(args.processes) as pool:
        futures = {job: pool.submit(one_run, args.set, *job) for job in jobs}
        done = {job: f.result() for job, f in futures.items()}
    print(f"failure models, {args.set} set (median over seeds; regret: best feasible - best found)")
    print()
    print(
        "| problem | seeds x trials | model | failed trials | regret | within 5 % | "
        "same trials as none |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for i, problem, seeds in chosen:
        for m in models_of(problem):
            runs = [done[(i, m, s)] for s in seeds]
            regret = [problem.best - r[1] for r in runs]
            within = "" if math.isnan(problem.worst) else _within(problem, runs)
            same = sum(done[(i, "none", s)][2] == done[(i, m, s)][2] for s in seeds)
            print(
                f"| {problem.name} | {len(seeds)} x {problem.trials} | {m} | "
                f"{statistics.median(r[0] for r in runs):g} | {statistics.median(regret):.4g} | "
                f"{within} | {same} / {len(seeds)} |"
            )
    return 0


def _within(problem: Problem, runs: list[tuple[int, float, list[float]]]) -> str:
    level = (
        0.95 * problem.best
        if problem.best > 0
        else problem.best - 0.05 * (problem.best - problem.worst)
    )
    return f"{sum(r[1] >= level for r in runs)} / {len(runs)}"


if __name__ == "__main__":
    sys.exit(main())
