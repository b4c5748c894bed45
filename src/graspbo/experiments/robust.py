"""Experiment 6, grasps under pose noise: unscented BO against BO and random search.

Every run makes ``robust_trials`` (60) trials on the noisy objective of Table I (the
executed palm pose moved by N(0, 2 mm) per axis and turned by N(0, 0.02 rad) per axis,
N(0, 0.01) on the measured quality; trial k of seed s draws from ``noise_seed(s, k)``), in
the 2-D space (``distance_m``, ``offset_m``) of the seven objects and in a 3-D space
(``distance_m``, ``offset_m``, ``roll_rad``) of the paper's Figs 10-12 objects; and, as a
control, in the 2-D space with every trial executed exactly as commanded (a simulator's
view, as a simulator would run the commanded grasp), scored the same way. After each
trial the grasp the run would report is scored by its **robust quality**: the mean and the
10th percentile of its quality over ``robust_executions`` (64) executions with the same pose
noise (no output noise), execution j's pose error drawn from ``(ROBUST_SEED, j)`` for every
grasp (common random numbers, :meth:`GraspSimulator.robust_quality`).

The methods, each seeded like the other experiments and with its EI stop rule off:

* ``random``: uniform in the box; reports its best observation;
* ``bo``: graspbo's BO (default BOConfig); reports its best observation (its default);
* ``bo_posterior_mean``: the same BO runs, reporting the observed point with the best GP
  posterior mean (``--incumbent posterior_mean``): a model-based pick without UBO;
* ``ubo``: unscented BO (``--strategy ubo``, alpha = 0, kappa = 3 - d) with the input noise
  each parameter gets from the executed pose (2 mm for a translation, 0.02 rad for the roll,
  :func:`graspbo_common.objects.executed_noise_sd`); reports the sample with the best
  unscented mean.

``robust/maps/<object>.npz`` holds a robust scan of each 2-D space (``graspbo scan --robust``
on a coarser grid than the truth scan: every point costs ``robust_map_executions`` + 1
closings), which the figures draw with the grasps the runs reported.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from graspbo_common.grasping import DEFAULT_PHYSICS, LEGACY_PHYSICS
from graspbo_common.objects import OBJECT_NAMES, executed_noise_sd, grasp_space
from numpy.typing import NDArray

from graspbo.experiments.comparison import verdict
from graspbo.experiments.files import write_json
from graspbo.experiments.settings import NOISE, Plan, noise_seed
from graspbo.experiments.simulator_pool import map_runs, simulator

__all__ = [
    "METHODS",
    "ROBUST_DIR",
    "ROBUST_SEED",
    "SETTINGS",
    "RobustRun",
    "robust_map_command",
    "run_robust",
]

ROBUST_DIR = "robust"
ROBUST_SEED = 2016  # one set of pose errors for every grasp scored (common random numbers)
METHODS = ("random", "bo", "bo_posterior_mean", "ubo")
_STRATEGY = {"random": "random", "bo": "bo", "ubo": "ubo"}


@dataclass(frozen=True)
class Setting:
    parameters: tuple[str, ...]
    noisy: bool  # trials observed with the pose and output noise (else executed exactly)
    title: str


TWO_D = ("distance_m", "offset_m")
# The paper's 2-D space with its noise; the same space learnt from exact executions (a
# simulator that runs the commanded grasp), scored the same way; and a
# 3-D space with the hand's roll about the approach.
SETTINGS = {
    "2d": Setting(TWO_D, True, "2-D, the paper's noise"),
    "2d_exact": Setting(TWO_D, False, "2-D, trials executed exactly"),
    "3d": Setting((*TWO_D, "roll_rad"), True, "3-D (with roll), the paper's noise"),
}
Array = NDArray[np.float64]


@dataclass(frozen=True)
class RobustRun:
    strategy: str  # random, bo or ubo (a bo run also yields bo_posterior_mean)
    setting: str  # a key of SETTINGS
    object_name: str
    seed: int
    n_trials: int
    executions: int
    physics: str = DEFAULT_PHYSICS


def input_noise(names: Sequence[str]) -> tuple[float, ...]:
    """UBO's input noise in the experiment: what each parameter gets from the pose noise."""
    return tuple(executed_noise_sd(n, NOISE.position_m, NOISE.rotation_rad) for n in names)


def _run(run: RobustRun) -> tuple[RobustRun, dict[str, Array]]:
    from graspbo_optimizer.optimizer import BOConfig, Optimizer
    from graspbo_worker.simulator import EvaluationError, PoseNoise

    setting = SETTINGS[run.setting]
    names = setting.parameters
    space = grasp_space(run.object_name, list(names))
    config = BOConfig(
        stop_ei=0.0, input_noise=input_noise(names) if run.strategy == "ubo" else None
    )
    opt = Optimizer(space, run.strategy, run.seed, config)  # type: ignore[arg-type]
    observation_noise = (
        PoseNoise(NOISE.position_m, NOISE.rotation_rad, NOISE.output) if setting.noisy else None
    )
    started = time.perf_counter()
    observed: list[float] = []
    noise_free: list[float] = []
    units: list[Array] = []
    reported: dict[str, list[Any]] = {"": [], "posterior_mean": []}
    for k in range(run.n_trials):
        trial = opt.ask()
        units.append(trial.unit)
        try:
            outcome = simulator().evaluate(
                run.object_name, trial.params, noise=observation_noise,
                seed=noise_seed(run.seed, k), physics=run.physics,
            )  # fmt: skip
        except EvaluationError as exc:  # a closing that did not come to rest: a failed trial
            opt.tell_failed(trial.trial, str(exc))
            observed.append(float("nan"))
            noise_free.append(float("nan"))
        else:
            opt.tell(trial.trial, outcome.quality)
            observed.append(outcome.quality)
            clean = outcome.quality_noise_free
            noise_free.append(outcome.quality if clean is None else clean)
        reported[""].append(opt.incumbent())
        if run.strategy == "bo":
            reported["posterior_mean"].append(opt.incumbent("posterior_mean"))
    seconds = time.perf_counter() - started
    fields: dict[str, Array] = {
        "observed": np.array(observed),
        "noise_free": np.array(noise_free),
        "unit": np.array(units),
        "seconds": np.array(seconds),
        # The final GP's length scales (unit box; random: its never-fitted defaults): UBO's
        # sigma points matter where they are not small against the input noise.
        "lengthscale": opt.hyperparameters.per_axis(len(names)).copy(),
    }
    return run, fields | _scores(run, reported)


def _scores(run: RobustRun, reported: dict[str, list[Any]]) -> dict[str, Array]:
    """The robust mean and 10th percentile of the grasp reported after each trial, by each
    rule (``""``: the method's own); a grasp reported again is not executed again."""
    from graspbo_worker.simulator import EvaluationError, PoseNoise

    execution_noise = PoseNoise(NOISE.position_m, NOISE.rotation_rad, 0.0)
    scored: dict[int, tuple[float, float]] = {}

    def robust(record: Any) -> tuple[float, float]:
        if record is None:
            return float("nan"), float("nan")
        if record.trial not in scored:
            try:
                r = simulator().robust_quality(
                    run.object_name, record.params, execution_noise, run.executions,
                    seed=ROBUST_SEED, physics=run.physics,
                )  # fmt: skip
            except EvaluationError:  # its noise-free closing, or every execution, failed
                scored[record.trial] = (float("nan"), float("nan"))
            else:
                scored[record.trial] = (r.mean, r.p10)
        return scored[record.trial]

    fields: dict[str, Array] = {}
    for rule, records in reported.items():
        if not records:
            continue
        prefix = f"{rule}_" if rule else ""
        values = np.array([robust(r) for r in records])
        fields[f"{prefix}robust_mean"] = values[:, 0]
        fields[f"{prefix}robust_p10"] = values[:, 1]
        fields[f"{prefix}reported_trial"] = np.array(
            [-1 if r is None else r.trial for r in records]
        )
    return fields


# Slowest first, so that the last runs in the pool are short ones.
_COST = {"ubo": 0, "bo": 1, "random": 2}


def run_robust_runs(runs: Sequence[RobustRun], processes: int) -> dict[str, dict[str, Array]]:
    """Every run's fields stacked over seeds, keyed ``<setting>/<method>/<object>``."""
    ordered = sorted(runs, key=lambda r: (_COST[r.strategy], r.setting, r.object_name, r.seed))
    results = map_runs(_run, ordered, processes, what="robust runs")
    grouped: dict[str, dict[str, list[Array]]] = {}
    for run, fields in sorted(results, key=lambda r: r[0].seed):
        for method, prefix in _methods_of(run.strategy):
            g = grouped.setdefault(f"{run.setting}/{method}/{run.object_name}", {"seeds": []})
            g["seeds"].append(np.array(run.seed))
            for name in ("observed", "noise_free", "unit", "seconds", "lengthscale"):
                g.setdefault(name, []).append(fields[name])
            for name in ("robust_mean", "robust_p10", "reported_trial"):
                g.setdefault(name, []).append(fields[prefix + name])
    return {key: {k: np.stack(v) for k, v in g.items()} for key, g in grouped.items()}


def _methods_of(strategy: str) -> list[tuple[str, str]]:
    if strategy == "bo":
        return [("bo", ""), ("bo_posterior_mean", "posterior_mean_")]
    return [(strategy, "")]


def save_robust_curves(path: Path, curves: dict[str, dict[str, Array]]) -> None:
    arrays: dict[str, Any] = {
        f"{key}/{field}": value for key, g in curves.items() for field, value in g.items()
    }
    np.savez_compressed(path, **arrays)


def load_robust_curves(path: Path) -> dict[str, dict[str, Array]]:
    curves: dict[str, dict[str, Array]] = {}
    with np.load(path) as data:
        for name in data.files:
            setting, method, object_name, field = name.split("/")
            curves.setdefault(f"{setting}/{method}/{object_name}", {})[field] = data[name]
    return curves


def robust_map_command(object_name: str, grid: int, executions: int, out: Path) -> str:
    """The stand-alone command that makes the same robust scan."""
    return (
        f"graspbo scan --object {object_name} --dims 2 --grid {grid} --robust {executions} "
        f"--noise-position-m {NOISE.position_m:g} --noise-rotation-rad {NOISE.rotation_rad:g} "
        f"--seed {ROBUST_SEED} --out {out / ROBUST_DIR / 'maps' / object_name}.npz"
    )


def _robust_maps(out: Path, plan: Plan) -> dict[str, Any]:
    """A robust scan of every object's 2-D space (reused when its settings match)."""
    import os

    from graspbo_worker.scan import RobustSettings, scan

    folder = out / ROBUST_DIR / "maps"
    folder.mkdir(parents=True, exist_ok=True)
    settings = RobustSettings(
        plan.robust_map_executions, NOISE.position_m, NOISE.rotation_rad, ROBUST_SEED
    )
    maps: dict[str, Any] = {}
    for name in OBJECT_NAMES:
        npz = folder / f"{name}.npz"
        if not _map_matches(npz, plan.robust_map_grid, settings, plan.physics):
            workers = os.cpu_count() or 1 if plan.robust_map_grid > 15 else 1
            scan(
                name, grid=plan.robust_map_grid, dims=2, workers=workers, robust=settings,
                physics=plan.physics,
            ).save(npz)  # fmt: skip
        with np.load(npz) as data:
            maps[name] = {k: data[k] for k in data.files}
    return maps


def _map_matches(npz: Path, grid: int, settings: Any, physics: str) -> bool:
    if not npz.exists():
        return False
    with np.load(npz) as data:
        made_with = str(data["physics"]) if "physics" in data.files else LEGACY_PHYSICS
        return (
            made_with == physics
            and "robust_mean" in data.files
            and data["robust_mean"].shape == (grid, grid)
            and int(data["robust_executions"]) == settings.executions
            and int(data["robust_seed"]) == settings.seed
            and float(data["robust_noise_position_m"]) == settings.position_m
            and float(data["robust_noise_rotation_rad"]) == settings.rotation_rad
        )


def map_summary(data: dict[str, Any]) -> dict[str, Any]:
    """The best robust grasp of a map and the robust value of the noise-free best (failed
    cells, NaN, left out)."""
    axes = (data["axis_distance_m"], data["axis_offset_m"])
    quality, mean = data["quality"], data["robust_mean"]
    best_clean = np.unravel_index(int(np.nanargmax(quality)), quality.shape)
    best_robust = np.unravel_index(int(np.nanargmax(mean)), mean.shape)

    def at(index: tuple[Any, ...]) -> dict[str, float]:
        return {"distance_m": float(axes[0][index[0]]), "offset_m": float(axes[1][index[1]])}

    return {
        "max_noise_free": float(np.nanmax(quality)),
        "argmax_noise_free": at(best_clean),
        "robust_at_noise_free_max": float(mean[best_clean]),
        "max_robust_mean": float(np.nanmax(mean)),
        "argmax_robust_mean": at(best_robust),
        "max_robust_p10": float(np.nanmax(data["robust_p10"])),
        "noise_free_at_robust_max": float(quality[best_robust]),
    }


def _summarise(g: dict[str, Array]) -> dict[str, Any]:
    final_mean, final_p10 = g["robust_mean"][:, -1], g["robust_p10"][:, -1]
    distance_zero = g["unit"][np.arange(len(final_mean)), g["reported_trial"][:, -1], 0] < 1e-3
    return {
        "seeds": len(final_mean),
        "median_robust_mean": float(np.nanmedian(final_mean)),
        "median_robust_p10": float(np.nanmedian(final_p10)),
        "mean_robust_mean": float(np.nanmean(final_mean)),
        "area_robust_mean": float(np.nanmean(g["robust_mean"])),
        # Reported grasps commanded with the palm on the object (distance_m = 0).
        "reported_at_distance_zero": float(distance_zero.mean()),
        "run_seconds": float(g["seconds"].mean()),
        "median_lengthscale": np.median(g["lengthscale"], axis=0).tolist(),
    }


def _verdicts(a: dict[str, Array], b: dict[str, Array]) -> dict[str, Any]:
    return {
        "mean": verdict(a["robust_mean"], b["robust_mean"]),
        "p10": verdict(a["robust_p10"], b["robust_p10"]),
    }


PAIRS = (("ubo", "bo"), ("ubo", "random"), ("ubo", "bo_posterior_mean"), ("bo", "random"))


def run_robust(out: Path, plan: Plan, command: str) -> dict[str, Any]:
    folder = out / ROBUST_DIR
    folder.mkdir(parents=True, exist_ok=True)
    maps = _robust_maps(out, plan)
    objects_of = {
        name: OBJECT_NAMES if len(setting.parameters) == 2 else plan.robust_3d_objects
        for name, setting in SETTINGS.items()
    }
    runs = [
        RobustRun(strategy, name, o, s, plan.robust_trials, plan.robust_executions, plan.physics)
        for name, objects in objects_of.items()
        for strategy in _STRATEGY
        for o in objects
        for s in range(plan.robust_seeds)
    ]
    curves = run_robust_runs(runs, plan.processes)
    save_robust_curves(folder / "curves.npz", curves)
    record = {
        "command": command,
        "physics": plan.physics,
        "seeds": plan.robust_seeds,
        "trials": plan.robust_trials,
        "executions": plan.robust_executions,
        "robust_seed": ROBUST_SEED,
        "noise": vars(NOISE),
        "ubo_input_noise": {n: list(input_noise(s.parameters)) for n, s in SETTINGS.items()},
        "map": {
            "grid": plan.robust_map_grid,
            "executions": plan.robust_map_executions,
            "commands": {
                o: robust_map_command(o, plan.robust_map_grid, plan.robust_map_executions, out)
                for o in OBJECT_NAMES
            },
        },
        "figures": _draw(out, plan, curves, maps, objects_of),
        "settings": {
            name: _summarise_setting(name, objects, curves, maps)
            for name, objects in objects_of.items()
        },
    }
    write_json(folder / "robust.json", record)
    return record


def _summarise_setting(
    name: str,
    objects: Sequence[str],
    curves: dict[str, dict[str, Array]],
    maps: dict[str, dict[str, Any]],
) -> dict[str, Any]:
    """Per object: each method's summary, the verdicts of PAIRS, UBO's input noise on the
    unit box (to set beside the GP's length scales) and, in 2-D, what the map says."""
    setting = SETTINGS[name]
    entries: dict[str, Any] = {}
    for o in objects:
        g = {m: curves[f"{name}/{m}/{o}"] for m in METHODS}
        entries[o] = {
            **{m: _summarise(g[m]) for m in METHODS},
            **{f"{a}_vs_{b}": _verdicts(g[a], g[b]) for a, b in PAIRS},
        }
        space = grasp_space(o, list(setting.parameters))
        widths = np.array([p.high - p.low for p in space.parameters])
        entries[o]["input_noise_unit"] = (
            np.array(input_noise(setting.parameters)) / widths
        ).tolist()
        if len(setting.parameters) == 2:
            entries[o]["map"] = map_summary(maps[o])
    return {
        "title": setting.title,
        "parameters": list(setting.parameters),
        "noisy": setting.noisy,
        "objects": entries,
    }


def _draw(
    out: Path,
    plan: Plan,
    curves: dict[str, dict[str, Array]],
    maps: dict[str, dict[str, Any]],
    objects_of: Mapping[str, Sequence[str]],
) -> dict[str, str]:
    """The curves of every setting and the maps of the 2-D ones; their paths under ``out``."""
    from graspbo.experiments.robust_plots import plot_maps, plot_robust_curves

    figures = {f"curves_{name}": f"{ROBUST_DIR}/robust_{name}.png" for name in SETTINGS}
    figures |= {f"maps_{name}": f"{ROBUST_DIR}/maps_{name}.png" for name in ("2d", "2d_exact")}
    references = {o: map_summary(maps[o])["max_robust_mean"] for o in OBJECT_NAMES}
    for name, setting in SETTINGS.items():
        plot_robust_curves(
            {
                o: {m: curves[f"{name}/{m}/{o}"]["robust_mean"] for m in METHODS}
                for o in objects_of[name]
            },
            references if len(setting.parameters) == 2 else {},
            out / figures[f"curves_{name}"],
            f"{setting.title} ({', '.join(setting.parameters)}): robust quality of the reported "
            f"grasp (mean of {plan.robust_executions} executions), mean ± sd over "
            f"{plan.robust_seeds} seeds",
        )
    for name in ("2d", "2d_exact"):
        plot_maps(
            maps,
            {
                m: {o: _final_reported(curves[f"{name}/{m}/{o}"]) for o in OBJECT_NAMES}
                for m in ("bo", "ubo")
            },
            out / figures[f"maps_{name}"],
            f"{SETTINGS[name].title}: noise-free quality (top) and robust mean of "
            f"{plan.robust_map_executions} executions (bottom), with each run's reported grasp "
            f"at trial {plan.robust_trials}",
        )
    return figures


def _final_reported(g: dict[str, Array]) -> Array:
    """The unit point each seed reports after its last trial, (seeds, d)."""
    rows = np.arange(g["unit"].shape[0])
    return g["unit"][rows, g["reported_trial"][:, -1]]
