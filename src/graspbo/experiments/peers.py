"""Experiment 5: peers on the same objective and seeds as BO vs random.

scikit-optimize ``gp_minimize`` (EI), Optuna TPE and Optuna GPSampler
(:mod:`graspbo.experiments.searchers`) each run ``curve_trials`` trials on seeds
0..k-1 (k per peer, see the plan). The BO
curves are those of the BO vs random experiment when it ran with at least as many seeds
and the same trials, else BO runs here too. Verdicts compare BO on the peer's seeds only.
A peer whose library is not installed is reported as such.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from graspbo_common.grasping import LEGACY_PHYSICS
from graspbo_common.objects import OBJECT_NAMES

from graspbo.experiments.comparison import (
    boundary_share,
    curve_matrix,
    summarise_method,
    verdict,
)
from graspbo.experiments.curve_plots import plot_curves
from graspbo.experiments.curves import CurveRun, load_curves, run_curves, save_curves
from graspbo.experiments.files import write_json
from graspbo.experiments.searchers import PEERS, missing_requirement
from graspbo.experiments.settings import NOISE, Plan
from graspbo.experiments.table1 import PERCENTS
from graspbo.experiments.truth import load_truth

__all__ = ["run_peers"]

PEERS_DIR = "peers"


def _bo_curves(out: Path, plan: Plan, seeds: int) -> dict[str, Any] | None:
    path = out / "random" / "curves.npz"
    if not path.exists():
        return None
    # BO's curves of BO vs random, if they were made with the same grasper.
    record = out / "random" / "random.json"
    made_with = (
        json.loads(record.read_text()).get("physics", LEGACY_PHYSICS) if record.exists() else None
    )
    if made_with != plan.physics:
        return None
    curves = load_curves(path)
    for o in OBJECT_NAMES:
        g = curves.get(f"bo/{o}")
        if g is None or len(g["seeds"]) < seeds or g["observed"].shape[1] != plan.curve_trials:
            return None
    return {k: v for k, v in curves.items() if k.startswith("bo/")}


def run_peers(out: Path, plan: Plan, command: str) -> dict[str, Any]:
    truth = load_truth(out, physics=plan.physics)["objects"]
    folder = out / PEERS_DIR
    folder.mkdir(parents=True, exist_ok=True)
    status = {p: missing_requirement(p) or "ran" for p in PEERS}
    ready = [p for p in PEERS if status[p] == "ran"]
    most = max([plan.peer_seed_count(p) for p in ready], default=0)
    runs = [
        CurveRun(p, o, s, plan.curve_trials, physics=plan.physics)
        for p in ready
        for o in OBJECT_NAMES
        for s in range(plan.peer_seed_count(p))
    ]
    bo = _bo_curves(out, plan, most)
    bo_source = "random/curves.npz"
    if bo is None:
        bo_source = "run here"
        runs += [
            CurveRun("bo", o, s, plan.curve_trials, physics=plan.physics)
            for o in OBJECT_NAMES
            for s in range(most)
        ]
    curves = run_curves(runs, plan.processes) if runs else {}
    save_curves(folder / "curves.npz", {k: v for k, v in curves.items() if not k.startswith("bo/")})
    if bo is None:
        bo = {k: v for k, v in curves.items() if k.startswith("bo/")}
    panels: dict[str, dict[str, Any]] = {}
    objects: dict[str, Any] = {}
    for o in OBJECT_NAMES:
        panels[o], objects[o] = _compare_object(o, bo, curves, ready, truth[o])
    figure = f"{PEERS_DIR}/peers.png"
    if ready:
        plot_curves(
            panels,
            truth,
            out / figure,
            "BO vs peers: incumbent quality, mean ± sd over seeds (in brackets)",
        )
    record = {
        "command": command,
        "physics": plan.physics,
        "trials": plan.curve_trials,
        "seeds": {p: plan.peer_seed_count(p) for p in PEERS},
        "status": status,
        "bo_curves": bo_source,
        "noise": vars(NOISE),
        "figure": figure if ready else None,
        "objects": objects,
    }
    write_json(folder / "peers.json", record)
    return record


def _compare_object(
    o: str,
    bo: dict[str, Any],
    curves: dict[str, Any],
    ready: list[str],
    truth: dict[str, Any],
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One object's curve matrices (for the figure) and summaries: BO's, and each peer's
    with BO on the peer's own seeds and the verdict between them."""
    C_bo = curve_matrix(bo[f"bo/{o}"]["observed"], bo[f"bo/{o}"]["noise_free"])
    panel = {"bo": C_bo}
    entry: dict[str, Any] = {
        "bo": summarise_method(C_bo, truth, PERCENTS),
        "bo_boundary_share": boundary_share(bo[f"bo/{o}"]["unit"]),
    }
    for p in ready:
        g = curves[f"{p}/{o}"]
        C = curve_matrix(g["observed"], g["noise_free"])
        panel[p] = C
        entry[p] = {
            **summarise_method(C, truth, PERCENTS),
            "run_seconds": float(g["seconds"].mean()),
            "bo_on_same_seeds": summarise_method(C_bo[: C.shape[0]], truth, PERCENTS),
            "bo_vs_peer": verdict(C_bo[: C.shape[0]], C),
            "boundary_share": boundary_share(g["unit"]),
        }
    return panel, entry
