"""BO configurations side by side: simple regret on the synthetic objectives, and the
incumbent on the grasp objects.

Used to pick the defaults of BOConfig by measurement (docs/optimizer.md says which).

    uv run python bench/compare_configs.py --seeds 10 --trials 40
    uv run python bench/compare_configs.py --configs "bo,bo prior=botorch"
    uv run python bench/compare_configs.py --grasp --seeds 20 --trials 60 [--noisy]

A grasp configuration with ``incumbent=posterior_mean`` scores the trial its optimiser
reports (``Optimizer.incumbent()``) instead of the best observation. The peers
(``skopt_gp``, ``optuna_tpe``, ``optuna_gp``: ``graspbo.experiments.searchers``) run on the
same objectives, budgets and seeds; they need ``uv sync --group bench`` (and
``bench/install-torch.sh`` for ``optuna_gp``).

Synthetic: median simple regret over seeds; configurations with the EI stop rule on
("... stop=..." and "bo defaults ...") also say how many seeds EI stopped and the worst
regret among those. Grasp (``--grasp``): the 2-D grasp space of
each object, ``--trials`` trials per seed, noise-free unless ``--noisy`` (the experiments'
pose and output noise); per configuration the mean over seeds of the area under the
incumbent curve (the mean noise-free quality of the best observed trial so far, over the
trials) and of the final incumbent, and a two-sided Mann-Whitney test of the areas against
``random`` (better / worse at p < 0.05, else ``~``). Runs go to ``--processes`` spawned
processes.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numpy as np
from graspbo_common.synthetic import SYNTHETIC
from graspbo_optimizer.loop import run_sequential
from graspbo_optimizer.optimizer import BOConfig, Optimizer

from graspbo.experiments.robust import ROBUST_SEED
from graspbo.experiments.searchers import PEERS, missing_requirement, search
from graspbo.experiments.settings import NOISE, noise_seed
from graspbo.experiments.simulator_pool import map_runs, simulator

# Every configuration is the paper's set-up (one random x0, bare ML-II, the paper's stop
# rule) changed only where its name says, so that a name measures the same thing whatever
# BOConfig's defaults are. "stop=..." keeps the EI stop rule on; the others run the budget.
PAPER = {
    "n_initial": 1,
    "initial_design": "random",
    "hyperprior": "none",
    "stop_rule": "paper",
    "ard": False,
}
SOBOL5 = {"n_initial": 5, "initial_design": "sobol"}
NO_STOP = {"stop_ei": 0.0}


def _bo(**changes: Any) -> tuple[str, BOConfig]:
    return "bo", BOConfig(**{**PAPER, **changes})


CONFIGS: dict[str, tuple[str, BOConfig]] = {
    # The paper's config keeps random search's draws the same whatever the defaults are.
    "random": ("random", BOConfig(**PAPER)),
    "bo xi=paper": _bo(xi_mode="paper", **NO_STOP),
    "bo xi=per_point": _bo(xi_mode="per_point", **NO_STOP),
    "bo xi=0.01": _bo(xi_mode="fixed", xi_fixed=0.01, **NO_STOP),
    "bo xi=per_point sobol5": _bo(xi_mode="per_point", **SOBOL5, **NO_STOP),
    "bo": _bo(**NO_STOP),
    "bo prior=noise": _bo(hyperprior="noise", **NO_STOP),
    "bo prior=botorch": _bo(hyperprior="botorch", **NO_STOP),
    "bo prior=botorch sobol5": _bo(hyperprior="botorch", **SOBOL5, **NO_STOP),
    "bo stop=paper": _bo(),
    "bo stop=robust": _bo(stop_rule="robust"),
    "bo stop=paper prior=botorch": _bo(hyperprior="botorch"),
    "bo stop=robust prior=botorch": _bo(stop_rule="robust", hyperprior="botorch"),
    "bo stop=paper prior=botorch sobol5": _bo(hyperprior="botorch", **SOBOL5),
    "bo stop=robust prior=botorch sobol5": _bo(stop_rule="robust", hyperprior="botorch", **SOBOL5),
    "bo defaults": ("bo", BOConfig()),
    "bo defaults incumbent=posterior_mean": ("bo", BOConfig(incumbent="posterior_mean")),
    "bo defaults isotropic": ("bo", BOConfig(ard=False)),
    # The grasp spaces' translations under the experiments' 2 mm pose noise.
    "ubo defaults": ("ubo", BOConfig(input_noise=(0.002, 0.002))),
    "ubo alpha=0.5": ("ubo", BOConfig(input_noise=(0.002, 0.002), ubo_alpha=0.5)),
    "ubo noise=4mm": ("ubo", BOConfig(input_noise=(0.004, 0.004))),
    "bo defaults ard": ("bo", BOConfig(ard=True)),
    "bo defaults xi=0": ("bo", BOConfig(xi_mode="fixed", xi_fixed=0.0)),
    "bo defaults ard xi=0": ("bo", BOConfig(ard=True, xi_mode="fixed", xi_fixed=0.0)),
}
GRASP_CONFIGS = "random,bo,bo prior=noise,bo prior=botorch,bo prior=botorch sobol5"


def _grasp_run(
    task: tuple[str, str, int, int, bool, int],
) -> tuple[str, str, np.ndarray, float, float, tuple[float, float]]:
    """Noise-free incumbent quality after each trial of one (config, object, seed) run, the
    share of its first 20 trials on a face of the unit box (a coordinate within 0.01) and
    on the face distance_m = 0 alone (where the palm starts on the object), and with
    ``robust`` > 0 the robust quality of the grasp the run reports (mean over that many
    executions with the experiments' pose noise, the same executions for every run)."""
    from graspbo_common.objects import grasp_space
    from graspbo_worker.simulator import PoseNoise

    name, object_name, seed, trials, noisy, robust = task
    space = grasp_space(object_name, 2)
    noise = PoseNoise(NOISE.position_m, NOISE.rotation_rad, NOISE.output) if noisy else None
    if name in PEERS:
        return (
            name,
            object_name,
            *_peer_grasp_run(name, object_name, seed, trials, noise),
            (float("nan"), float("nan")),
        )
    strategy, config = CONFIGS[name]
    opt = Optimizer(space, strategy, seed, config)  # type: ignore[arg-type]
    best_observed, incumbent, curve, on_face, on_near = -np.inf, -np.inf, [], 0, 0
    clean_of: dict[int, float] = {}
    for k in range(trials):
        trial = opt.ask()
        if k < 20:
            on_face += bool(np.any((trial.unit < 0.01) | (trial.unit > 0.99)))
            on_near += bool(trial.unit[0] < 0.01)
        outcome = simulator().evaluate(
            object_name, trial.params, noise=noise, seed=noise_seed(seed, k)
        )
        clean = (
            outcome.quality if outcome.quality_noise_free is None else outcome.quality_noise_free
        )
        opt.tell(trial.trial, outcome.quality)
        clean_of[trial.trial] = clean
        if opt.incumbent_rule == "observed":
            if outcome.quality > best_observed:
                best_observed, incumbent = outcome.quality, clean
        else:  # the optimiser's own pick among the observed trials
            chosen = opt.incumbent()
            incumbent = clean_of[chosen.trial] if chosen is not None else incumbent
        curve.append(incumbent)
    robust_of = (float("nan"), float("nan"))
    chosen = opt.incumbent()
    if robust > 0 and chosen is not None:
        r = simulator().robust_quality(
            object_name,
            chosen.params,
            PoseNoise(NOISE.position_m, NOISE.rotation_rad, 0.0),
            robust,
            seed=ROBUST_SEED,
        )
        robust_of = (r.mean, r.p10)
    share = min(20, trials)
    return name, object_name, np.array(curve), on_face / share, on_near / share, robust_of


def _peer_grasp_run(
    name: str, object_name: str, seed: int, trials: int, noise: Any
) -> tuple[np.ndarray, float, float]:
    from graspbo_common.objects import grasp_space

    space = grasp_space(object_name, 2)
    best_observed, incumbent, curve, on_face, on_near = -np.inf, -np.inf, [], 0, 0

    def f(params: Any) -> float:
        nonlocal best_observed, incumbent, on_face, on_near
        k = len(curve)
        if k < 20:
            unit = space.to_unit(dict(params))
            on_face += bool(np.any((unit < 0.01) | (unit > 0.99)))
            on_near += bool(unit[0] < 0.01)
        outcome = simulator().evaluate(
            object_name, dict(params), noise=noise, seed=noise_seed(seed, k)
        )
        clean = (
            outcome.quality if outcome.quality_noise_free is None else outcome.quality_noise_free
        )
        if outcome.quality > best_observed:
            best_observed, incumbent = outcome.quality, clean
        curve.append(incumbent)
        return outcome.quality

    search(name, f, space, trials, seed)
    return np.array(curve), on_face / min(20, trials), on_near / min(20, trials)


def _check_names(names: list[str]) -> None:
    for name in names:
        if name not in CONFIGS and name not in PEERS:
            raise SystemExit(f"unknown configuration {name!r}: expected one of CONFIGS or {PEERS}")
        if name in PEERS and (why := missing_requirement(name)) is not None:
            raise SystemExit(f"{name}: {why}")


def _peer_best(name: str, objective: Any, trials: int, seed: int) -> float:
    values: list[float] = []

    def f(params: Any) -> float:
        values.append(objective.function(params))
        return values[-1]

    search(name, f, objective.space, trials, seed)
    return max(values)


def _synthetic_regrets(
    name: str, obj_name: str, seeds: int, trials: int
) -> tuple[list[float], list[float]]:
    """Simple regret per seed, and the regrets of the seeds that EI stopped."""
    objective = SYNTHETIC[obj_name]
    assert objective.optimum is not None
    regrets, stopped = [], []
    for seed in range(seeds):
        if name in PEERS:
            regrets.append(objective.optimum - _peer_best(name, objective, trials, seed))
            continue
        strategy, config = CONFIGS[name]
        opt = Optimizer(objective.space, strategy, seed, config)  # type: ignore[arg-type]
        result = run_sequential(objective, opt, trials)
        assert result.best is not None and result.best.value is not None
        regrets.append(objective.optimum - result.best.value)
        if result.stopped_by == "ei":
            stopped.append(regrets[-1])
    return regrets, stopped


def _area_verdict(area: np.ndarray, reference: np.ndarray) -> str:
    """ " +" / " -": better / worse than the reference by a two-sided Mann-Whitney test
    (p < 0.05), else " ~"."""
    from scipy.stats import mannwhitneyu

    if mannwhitneyu(area, reference, alternative="two-sided").pvalue >= 0.05:
        return " ~"
    return " +" if area.mean() > reference.mean() else " -"


def _robust_table(
    names: list[str],
    robust_of: dict[tuple[str, str], list[float]],
    robust: int,
    width: int,
    versus: str | None,
    statistic: str,
) -> None:
    """Median over seeds of the reported grasp's robust quality (its mean or 10th
    percentile over the executions), vs random (and vs ``versus``) by a two-sided
    Mann-Whitney test on the per-seed values."""
    from graspbo_common.objects import OBJECT_NAMES

    ours = [n for n in names if n not in PEERS]
    print(
        f"\nrobust quality of the reported grasp ({statistic} of {robust} executions, 2 mm / "
        "0.02 rad), median over seeds; vs random" + (f" / vs {versus}" if versus else "")
    )
    print(f"{'object':15s}" + "".join(f"{n:>{width}s}" for n in ours))
    for object_name in OBJECT_NAMES:
        reference = np.array(robust_of[("random", object_name)])
        cells = []
        for name in ours:
            values = np.array(robust_of[(name, object_name)])
            cell = f"{np.median(values):.3f}"
            if name != "random":
                cell += _median_verdict(values, reference)
            if versus is not None and name != versus:
                cell += " /" + _median_verdict(values, np.array(robust_of[(versus, object_name)]))
            cells.append(cell)
        print(f"{object_name:15s}" + "".join(f"{x:>{width}s}" for x in cells))


def _median_verdict(values: np.ndarray, reference: np.ndarray) -> str:
    from scipy.stats import mannwhitneyu

    if mannwhitneyu(values, reference, alternative="two-sided").pvalue >= 0.05:
        return " ~"
    return " +" if np.median(values) > np.median(reference) else " -"


def grasp_table(
    names: list[str],
    seeds: int,
    trials: int,
    noisy: bool,
    processes: int,
    versus: str | None = None,
    save: str | None = None,
    robust: int = 0,
) -> None:
    from graspbo_common.objects import OBJECT_NAMES

    tasks = [
        (n, o, s, trials, noisy, robust) for o in OBJECT_NAMES for n in names for s in range(seeds)
    ]
    started = time.perf_counter()
    results = map_runs(_grasp_run, tasks, processes, ordered=True)
    curves: dict[tuple[str, str], list[np.ndarray]] = {}
    faces: dict[str, list[float]] = {}
    near: dict[str, list[float]] = {}
    robust_of: dict[tuple[str, str], list[float]] = {}
    p10_of: dict[tuple[str, str], list[float]] = {}
    for name, object_name, curve, face, near_face, (robust_mean, robust_p10) in results:
        curves.setdefault((name, object_name), []).append(curve)
        faces.setdefault(name, []).append(face)
        near.setdefault(name, []).append(near_face)
        robust_of.setdefault((name, object_name), []).append(robust_mean)
        p10_of.setdefault((name, object_name), []).append(robust_p10)
    if save is not None:  # the incumbent curves, to look at again without rerunning
        np.savez_compressed(save, **{f"{n}/{o}": np.array(c) for (n, o), c in curves.items()})
    kind = "noisy (2 mm, 0.02 rad, 0.01)" if noisy else "noise-free"
    print(
        f"grasp objects, 2-D, {kind}, {trials} trials, {seeds} seeds "
        f"({time.perf_counter() - started:.0f} s on {processes} processes): "
        "mean area under the incumbent curve / final incumbent, vs random by area"
    )
    width = max(30, *(len(n) + 2 for n in names))
    print(f"{'object':15s}" + "".join(f"{n:>{width}s}" for n in names))
    better = dict.fromkeys(names, 0)
    for object_name in OBJECT_NAMES:
        cells = []
        reference = np.array([c.mean() for c in curves[("random", object_name)]])
        for name in names:
            c = np.array(curves[(name, object_name)])
            verdict = "" if name == "random" else _area_verdict(c.mean(axis=1), reference)
            better[name] += verdict == " +"
            cells.append(f"{c.mean():.3f} / {c[:, -1].mean():.3f}{verdict}")
        print(f"{object_name:15s}" + "".join(f"{x:>{width}s}" for x in cells), flush=True)
    print(f"{'better (area)':15s}" + "".join(f"{better[n]:>{width}d}" for n in names))
    shares = [f"{100 * float(np.mean(faces[n])):.0f} %" for n in names]
    print(f"{'first 20 on a face':15s}" + "".join(f"{x:>{width}s}" for x in shares))
    shares = [f"{100 * float(np.mean(near[n])):.0f} %" for n in names]
    print(f"{'... distance 0':15s}" + "".join(f"{x:>{width}s}" for x in shares))
    if robust > 0:
        _robust_table(names, robust_of, robust, width, versus, "mean")
        _robust_table(names, p10_of, robust, width, versus, "10th percentile")
    if versus is None:
        return
    others = [n for n in names if n != versus]
    print(f"\n{versus} against each by area (+ better, - worse, ~ no clear difference)")
    print(f"{'object':15s}" + "".join(f"{n:>{width}s}" for n in others))
    tally = {n: [0, 0] for n in others}
    for object_name in OBJECT_NAMES:
        mine = np.array(curves[(versus, object_name)]).mean(axis=1)
        cells = []
        for name in others:
            verdict = _area_verdict(mine, np.array(curves[(name, object_name)]).mean(axis=1))
            tally[name][0] += verdict == " +"
            tally[name][1] += verdict == " -"
            cells.append(verdict.strip())
        print(f"{object_name:15s}" + "".join(f"{x:>{width}s}" for x in cells))
    cells = [f"{b} better, {w} worse" for b, w in tally.values()]
    print(f"{'tally':15s}" + "".join(f"{x:>{width}s}" for x in cells))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--trials", type=int, default=40)
    parser.add_argument("--objectives", default="branin,six_hump_camel,hartmann3,hartmann6")
    parser.add_argument("--configs", default=None, help="comma list of names in CONFIGS")
    parser.add_argument("--grasp", action="store_true", help="the grasp objects instead")
    parser.add_argument("--noisy", action="store_true", help="grasp: the experiments' noise")
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--versus", default=None, help="grasp: this config against each other")
    parser.add_argument("--save", default=None, help="grasp: write the curves to this .npz")
    parser.add_argument(
        "--robust",
        type=int,
        default=0,
        metavar="N",
        help="grasp: score the reported grasp's "
        "robust quality over N executions (needs random among --configs)",
    )
    args = parser.parse_args()
    names = (args.configs or (GRASP_CONFIGS if args.grasp else ",".join(CONFIGS))).split(",")
    _check_names(names)
    if args.versus is not None and args.versus not in names:
        raise SystemExit(f"--versus {args.versus!r}: expected one of --configs")
    if args.grasp:
        grasp_table(
            names,
            args.seeds,
            args.trials,
            args.noisy,
            args.processes,
            args.versus,
            args.save,
            args.robust,
        )
        return
    print(f"median simple regret after {args.trials} trials over {args.seeds} seeds")
    width = max(30, *(len(n) + 2 for n in names))
    print(f"{'objective':16s}" + "".join(f"{n:>{width}s}" for n in names))
    for obj_name in args.objectives.split(","):
        row = []
        for name in names:
            regrets, stopped = _synthetic_regrets(name, obj_name, args.seeds, args.trials)
            cell = f"{statistics.median(regrets):.2e}"
            if name not in PEERS and CONFIGS[name][0] == "bo" and CONFIGS[name][1].stop_ei > 0:
                cell += f" ({len(stopped)} ei" + (f", <={max(stopped):.2g})" if stopped else ")")
            row.append(cell)
        print(f"{obj_name:16s}" + "".join(f"{c:>{width}s}" for c in row), flush=True)


if __name__ == "__main__":
    main()
