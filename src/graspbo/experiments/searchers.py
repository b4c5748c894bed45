"""The search methods compared on one objective: graspbo's BO, random search and peers.

Each method maximises ``f(params)`` over ``space`` with exactly ``n_trials`` calls, seeded
(graspbo's: ``f`` NaN is a failed trial).
The peers search the unit cube (``space.from_unit``) with their documented defaults, only
the acquisition named where it is a choice:

* ``bo``: graspbo's Optimizer with the default BOConfig, its EI stop rule off
  (``stop_ei = 0``) so that every run has ``n_trials`` trials;
* ``bo_ard``, ``bo_isotropic``: the same with the kernel's length scales forced (one per
  parameter, or the paper's one), whatever the default for the space's dimension;
* ``random``: graspbo's ``random`` strategy (uniform in the box);
* ``skopt_gp``: scikit-optimize ``gp_minimize(acq_func="EI")`` on -f (10 random initial
  points, Matérn-5/2 GP with a learnt noise level, L-BFGS on EI);
* ``optuna_tpe``: Optuna ``TPESampler`` (10 random start-up trials);
* ``optuna_gp``: Optuna ``GPSampler`` (10 random start-up trials, log EI; needs PyTorch,
  ``bench/install-torch.sh``).

A failed trial (NaN: a dynamic closing that did not come to rest) is Optuna's own failed
trial; scikit-optimize, which has none, is told the worst loss so far.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Callable, Mapping
from typing import Literal

import numpy as np
from graspbo_common.space import ParameterSpace

__all__ = ["METHODS", "PEERS", "missing_requirement", "search"]

Objective = Callable[[Mapping[str, float]], float]
PEERS = ("skopt_gp", "optuna_tpe", "optuna_gp")
_KERNELS: dict[str, bool | Literal["auto"]] = {"bo": "auto", "bo_ard": True, "bo_isotropic": False}
METHODS = (*_KERNELS, "random", *PEERS)
LABELS = {
    "bo": "graspbo BO (GP-EI-DIRECT)",
    "bo_ard": "graspbo BO, ARD kernel",
    "bo_isotropic": "graspbo BO, isotropic kernel",
    "random": "random search",
    "skopt_gp": "scikit-optimize gp_minimize (EI)",
    "optuna_tpe": "Optuna TPE",
    "optuna_gp": "Optuna GPSampler",
}
_REQUIRES = {"skopt_gp": ("skopt",), "optuna_tpe": ("optuna",), "optuna_gp": ("optuna", "torch")}


def missing_requirement(method: str) -> str | None:
    """Why ``method`` cannot run here (a module that is not installed), or None."""
    for module in _REQUIRES.get(method, ()):
        if importlib.util.find_spec(module) is None:
            hint = "bench/install-torch.sh" if module == "torch" else "uv sync --group bench"
            return f"{module} is not installed ({hint})"
    return None


def search(
    method: str, f: Objective, space: ParameterSpace, n_trials: int, seed: int
) -> list[int] | None:
    """Run ``method``; for graspbo's BO, also the trial (0-based) that the posterior-mean
    rule would report after each trial (the run itself reports the best observation)."""
    if method in _KERNELS or method == "random":
        return _graspbo(method, f, space, n_trials, seed)
    if method == "skopt_gp":
        _skopt(f, space, n_trials, seed)
    elif method in ("optuna_tpe", "optuna_gp"):
        _optuna(method, f, space, n_trials, seed)
    else:
        raise ValueError(f"unknown method {method!r}: expected one of {', '.join(METHODS)}")
    return None


def _graspbo(
    method: str, f: Objective, space: ParameterSpace, n_trials: int, seed: int
) -> list[int] | None:
    from graspbo_optimizer.optimizer import BOConfig, Optimizer

    bo = method in _KERNELS
    config = BOConfig(stop_ei=0.0, ard=_KERNELS[method]) if bo else BOConfig(stop_ei=0.0)
    opt = Optimizer(space, "bo" if bo else "random", seed, config)
    picks: list[int] = []
    for _ in range(n_trials):
        trial = opt.ask()
        value = f(trial.params)
        if math.isnan(value):  # a failed evaluation: never reaches the GP, as in the service
            opt.tell_failed(trial.trial, "the evaluation failed")
        else:
            opt.tell(trial.trial, value)
        if bo:
            chosen = opt.incumbent("posterior_mean")
            picks.append(-1 if chosen is None else chosen.trial)
    return picks if bo else None


def _skopt(f: Objective, space: ParameterSpace, n_trials: int, seed: int) -> None:
    from skopt import gp_minimize

    seen: list[float] = []

    def loss(u: list[float]) -> float:
        # gp_minimize takes no failed trial: one (NaN, a dynamic closing that did not come
        # to rest) is told as the worst loss so far, the usual stand-in for a crash (SMAC's
        # crash cost); it still counts as the trial it was, a NaN in the curves.
        value = -f(space.from_unit(np.asarray(u, dtype=float)))
        if math.isnan(value):
            return max(seen, default=0.0)
        seen.append(value)
        return value

    gp_minimize(
        loss,
        [(0.0, 1.0)] * space.dim,
        acq_func="EI",
        n_calls=n_trials,
        n_initial_points=min(10, n_trials),
        random_state=seed,
    )


def _optuna(method: str, f: Objective, space: ParameterSpace, n_trials: int, seed: int) -> None:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    if method == "optuna_gp":
        import torch

        torch.set_num_threads(1)  # one process per core already
        sampler: optuna.samplers.BaseSampler = optuna.samplers.GPSampler(seed=seed)
    else:
        sampler = optuna.samplers.TPESampler(seed=seed)
    study = optuna.create_study(direction="maximize", sampler=sampler)

    def objective(trial: optuna.Trial) -> float:
        u = np.array([trial.suggest_float(f"u{i}", 0.0, 1.0) for i in range(space.dim)])
        return f(space.from_unit(u))

    study.optimize(objective, n_trials=n_trials)
