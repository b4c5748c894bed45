"""Experiment 4, the paper's Figs 10-12: BO against random search, 2-D, noisy observations.

Both run ``curve_trials`` (60) trials per seed in-process (:mod:`graspbo.experiments.curves`)
on the same noisy objective as Table I; the curves are the incumbent's noise-free quality,
mean ± sd over seeds (:mod:`graspbo.experiments.comparison`). The plan's hand and objects
say what it runs on (the paper's seven objects and hand unless ``--hand`` / ``--objects``);
the paper's figures are drawn for its set-up, a figure per object otherwise.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from graspbo_common.mesh_object import MeshObject

from graspbo.experiments.comparison import (
    boundary_share,
    curve_matrix,
    picked_curve_matrix,
    summarise_method,
    verdict,
)
from graspbo.experiments.curve_plots import plot_curves
from graspbo.experiments.curves import CurveRun, run_curves, save_curves
from graspbo.experiments.files import write_json
from graspbo.experiments.settings import NOISE, Plan
from graspbo.experiments.table1 import PERCENTS
from graspbo.experiments.truth import load_truth

__all__ = ["PAPER_FIGURES", "run_bo_vs_random"]

RANDOM_DIR = "random"
# The objects of the paper's Figs 10, 11 and 12.
PAPER_FIGURES = (("fig10", "sphere"), ("fig11", "mug"), ("fig12", "star_prism"))


def _mesh(plan: Plan, name: str) -> MeshObject | None:
    target = plan.target(name)
    return None if isinstance(target, str) else target


def _runs(plan: Plan) -> list[CurveRun]:
    return [
        CurveRun(
            method,
            o,
            s,
            plan.curve_trials,
            hand=plan.hand,
            mesh=_mesh(plan, o),
            physics=plan.physics,
        )
        for method in ("bo", "random")
        for o in plan.objects
        for s in range(plan.random_seeds)
    ]


def run_bo_vs_random(out: Path, plan: Plan, command: str) -> dict[str, Any]:
    truth = load_truth(out, plan.hand, plan.objects, plan.physics)["objects"]
    folder = out / RANDOM_DIR
    folder.mkdir(parents=True, exist_ok=True)
    curves = run_curves(_runs(plan), plan.processes)
    save_curves(folder / "curves.npz", curves)
    panels: dict[str, dict[str, Any]] = {}
    objects: dict[str, Any] = {}
    for o in plan.objects:
        panels[o] = {
            m: curve_matrix(
                curves[f"{m}/{o}"]["observed"], curves[f"{m}/{o}"]["noise_free"], truth[o]["min"]
            )
            for m in ("bo", "random")
        }
        objects[o] = _summarise_object(o, curves, panels[o], truth[o])
    figures = {"all": f"{RANDOM_DIR}/bo_vs_random.png"}
    plot_curves(
        panels,
        truth,
        out / figures["all"],
        f"BO vs random search ({f'{plan.physics} closing' if plan.paper_setup else _label(plan)}"
        f"): incumbent quality, mean ± sd over {plan.random_seeds} seeds",
    )
    single = (
        [
            (fig, o, f"{fig.replace('fig', 'Fig. ')}: {o.replace('_', ' ')}")
            for fig, o in PAPER_FIGURES
        ]
        if plan.paper_setup
        else [(o, o, f"{o.replace('_', ' ')}, {_label(plan)}") for o in plan.objects]
    )
    for key, o, title in single:
        figures[key] = (
            f"{RANDOM_DIR}/{key}_{o}.png" if plan.paper_setup else f"{RANDOM_DIR}/{o}.png"
        )
        plot_curves({o: panels[o]}, truth, out / figures[key], f"{title}, BO vs random")
    record = {
        "command": command,
        "hand": plan.hand,
        "physics": plan.physics,
        "seeds": plan.random_seeds,
        "trials": plan.curve_trials,
        "noise": vars(NOISE),
        "figures": figures,
        "objects": objects,
    }
    write_json(folder / "random.json", record)
    return record


def _label(plan: Plan) -> str:
    return f"{plan.hand} hand, {plan.physics} closing"


def _summarise_object(
    o: str, curves: dict[str, Any], C: dict[str, Any], truth: dict[str, Any]
) -> dict[str, Any]:
    """One object's BO and random summaries, their verdicts, the posterior-mean pick's."""
    bo = curves[f"bo/{o}"]
    C_pick = picked_curve_matrix(bo["noise_free"], bo["posterior_pick"], truth["min"])
    return {
        "bo": summarise_method(C["bo"], truth, PERCENTS),
        "random": summarise_method(C["random"], truth, PERCENTS),
        "bo_vs_random": verdict(C["bo"], C["random"]),
        # The same BO runs had they reported the observed point with the best posterior
        # mean (--incumbent posterior_mean) instead of the best observation.
        "bo_posterior_mean": summarise_method(C_pick, truth, PERCENTS),
        "bo_posterior_mean_vs_random": verdict(C_pick, C["random"]),
        "bo_posterior_mean_vs_observed": verdict(C_pick, C["bo"]),
        "boundary_share": {m: boundary_share(curves[f"{m}/{o}"]["unit"]) for m in C},
        "near_face_share": {
            m: boundary_share(curves[f"{m}/{o}"]["unit"], near_only=True) for m in C
        },
        "run_seconds": {m: float(curves[f"{m}/{o}"]["seconds"].mean()) for m in C},
        "failed_trials": {m: int(np.isnan(curves[f"{m}/{o}"]["observed"]).sum()) for m in C},
    }
