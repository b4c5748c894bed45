"""Experiment 3, the paper's Table I: 2-D BO with noisy observations through the service.

Every run is a real ``graspbo run`` (embedded router, optimiser, worker processes over
Zenoh) as a subprocess, with the default BO settings and the noise of
:mod:`graspbo.experiments.settings`, until the stop rule or the trial budget. From its
journal (``trials.jsonl``: completed trials in completion order, each with its noisy
``value`` and ``value_noise_free``) come the incumbent curve and the trials to 5, 10 and
20 % of the global maximum (:mod:`graspbo.experiments.incumbent`).
"""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from graspbo_common.errors import GraspboError
from graspbo_common.objects import OBJECT_NAMES, grasp_space
from graspbo_common.progress import ProgressMeter

from graspbo.experiments.comparison import boundary_share
from graspbo.experiments.files import write_json
from graspbo.experiments.incumbent import (
    incumbent_quality,
    summarise_counts,
    threshold,
    trials_to_within,
)
from graspbo.experiments.settings import NOISE, Plan
from graspbo.experiments.truth import load_truth

__all__ = ["PAPER_TABLE1", "PERCENTS", "run_table1"]

TABLE1_DIR = "table1"
PERCENTS = (5, 10, 20)
# The paper's Table I (OpenRAVE, Barrett hand): total trials to the stop rule, then trials
# until a value within 5, 10 and 20 % of the global maximum.
PAPER_TABLE1: dict[str, tuple[int, int, int, int]] = {
    "sphere": (551, 14, 14, 14),
    "wine_glass": (306, 31, 19, 19),
    "cylinder": (485, 39, 20, 20),
    "mug": (331, 55, 55, 1),
    "cuboid": (564, 1, 1, 1),
    "rotated_cuboid": (388, 59, 59, 59),
    "star_prism": (402, 105, 105, 31),
}
RUN_TIMEOUT_S = 1800.0
EARLY_STOP_TRIALS = 10  # an EI stop this early says more about the GP fit than about EI
HYPERPARAMETERS = ("lengthscale", "signal_variance", "noise_variance")


def run_arguments(object_name: str, seed: int, plan: Plan, runs_dir: Path) -> list[str]:
    """``graspbo run`` arguments of one Table I run (default BO settings)."""
    return [
        "run",
        "--object",
        object_name,
        "--dims",
        "2",
        "--workers",
        str(plan.table1_workers),
        "--max-trials",
        str(plan.table1_max_trials),
        "--seed",
        str(seed),
        "--strategy",
        "bo",
        "--noise-position-m",
        str(NOISE.position_m),
        "--noise-rotation-rad",
        str(NOISE.rotation_rad),
        "--noise-output",
        str(NOISE.output),
        "--physics",
        plan.physics,
        "--json",
        "--quiet",
        "--no-record",
        "--no-journal-fsync",
        "--out",
        str(runs_dir),
        "--run-id",
        f"table1-{object_name}-s{seed}",
    ]


def _run_one(object_name: str, seed: int, plan: Plan, runs_dir: Path) -> dict[str, Any]:
    args = run_arguments(object_name, seed, plan, runs_dir)
    run_dir = runs_dir / args[-1]
    if run_dir.exists():  # a previous regeneration's run: this one replaces it
        shutil.rmtree(run_dir)
    started = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "graspbo.cli", *args],
        capture_output=True,
        text=True,
        timeout=RUN_TIMEOUT_S,
        check=False,
    )
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-3:]
        raise GraspboError(f"graspbo {' '.join(args)} exited {proc.returncode}: {' | '.join(tail)}")
    summary = json.loads(proc.stdout)
    return {"summary": summary, "wall_s": time.perf_counter() - started, "run_dir": run_dir}


def journal_curves(
    run_dir: Path, object_name: str
) -> tuple[list[float], list[float], int, np.ndarray]:
    """Observed and noise-free values of the completed trials in completion order, the
    number of failed trials, and the issued points in the unit box in trial order."""
    from graspbo_optimizer.journal import read_journal

    space = grasp_space(object_name, 2)
    observed: list[float] = []
    noise_free: list[float] = []
    issued: dict[int, np.ndarray] = {}
    failed = 0
    for record in read_journal(run_dir / "trials.jsonl"):
        if record["event"] == "issued":
            issued.setdefault(int(record["trial"]), space.to_unit(record["params"]))
        elif record["event"] == "completed":
            observed.append(float(record["value"]))
            clean = record.get("value_noise_free")
            noise_free.append(float(record["value"] if clean is None else clean))
        elif record["event"] == "failed":
            failed += 1
    units = np.array([issued[k] for k in sorted(issued)])
    return observed, noise_free, failed, units


def measure_run(
    observed: list[float], noise_free: list[float], truth: dict[str, Any]
) -> dict[str, Any]:
    """Trials to each percentage, against Q* and against the palm-clear maximum."""
    curve = incumbent_quality(observed, noise_free)
    out: dict[str, Any] = {"final_incumbent_quality": float(curve[-1]) if curve.size else None}
    for key, maximum in (("", truth["max"]), ("clear_", truth["max_palm_clear"])):
        for p in PERCENTS:
            level = threshold(maximum, truth["min"], p)
            out[f"{key}t{p}"] = trials_to_within(curve, level)
    out["curve"] = curve
    return out


def _shortest(value: float | str | None) -> float | None:
    """A hyperparameter as one number: with ARD the shortest length scale."""
    if isinstance(value, str):
        return min(float(x) for x in value.split())
    return value


def run_table1(out: Path, plan: Plan, command: str) -> dict[str, Any]:
    truth = load_truth(out, physics=plan.physics)["objects"]
    folder = out / TABLE1_DIR
    folder.mkdir(parents=True, exist_ok=True)
    runs_dir = out / "raw" / TABLE1_DIR
    jobs = [(o, s) for o in OBJECT_NAMES for s in range(plan.table1_seeds)]
    meter = ProgressMeter(len(jobs), "table1", unit="runs")
    with ThreadPoolExecutor(max_workers=plan.table1_parallel_runs) as pool:
        finished = []
        for done in pool.map(lambda job: _run_one(job[0], job[1], plan, runs_dir), jobs):
            finished.append(done)
            meter.update(len(finished))
    meter.close()
    rows: list[dict[str, Any]] = []
    curves: dict[str, Any] = {}  # numpy's stub would match ndarray values to allow_pickle
    for (object_name, seed), done in zip(jobs, finished, strict=True):
        row, curves[f"{object_name}/s{seed}"] = _row(object_name, seed, done, truth[object_name])
        rows.append(row)
    with (folder / "runs.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if v is None else v for k, v in row.items()})
    np.savez_compressed(folder / "incumbent_curves.npz", **curves)
    example = "graspbo " + " ".join(run_arguments("mug", 0, plan, Path("runs")))
    record = {
        "command": command,
        "run_command_example": example,
        "physics": plan.physics,
        "seeds": plan.table1_seeds,
        "max_trials": plan.table1_max_trials,
        "workers": plan.table1_workers,
        "parallel_runs": plan.table1_parallel_runs,
        "noise": vars(NOISE),
        "objects": {
            o: _summarise_object(o, [r for r in rows if r["object"] == o], truth[o])
            for o in OBJECT_NAMES
        },
    }
    write_json(folder / "table1.json", record)
    return record


def _row(
    object_name: str, seed: int, done: dict[str, Any], truth: dict[str, Any]
) -> tuple[dict[str, Any], np.ndarray]:
    """One run's line of runs.csv, and its incumbent curve, from its journal and summary."""
    observed, noise_free, failed, units = journal_curves(done["run_dir"], object_name)
    measured = measure_run(observed, noise_free, truth)
    curve = measured.pop("curve")
    summary = done["summary"]
    row = {
        "object": object_name,
        "seed": seed,
        "trials": summary["counts"]["trials"],
        "stopped_by": summary["stopped_by"],
        "stop_detail": summary.get("stop_detail"),
        "degenerate_fits": summary.get("degenerate_fits"),
        "failed": failed,
        **measured,
        "boundary_share_first_20": boundary_share(units[None]),
        # The GP at the end: a run that EI stopped early shows why. With ARD the length
        # scale is per parameter ("0.21 0.9": distance_m, offset_m).
        **{
            f"final_{k}": " ".join(f"{x:.6g}" for x in v) if isinstance(v, list) else v
            for k, v in summary["hyperparameters"].items()
        },
        "run_seconds": round(summary["seconds"], 2),
        "wall_seconds": round(done["wall_s"], 2),
    }
    return row, curve


def _summarise_object(
    object_name: str, mine: list[dict[str, Any]], truth: dict[str, Any]
) -> dict[str, Any]:
    """Table I's entry of one object over its runs, beside the paper's."""
    return {
        "trials": summarise_counts([r["trials"] for r in mine]),
        "stopped_by_ei": sum(r["stopped_by"] == "ei" for r in mine),
        "stopped_by_ei_within_10": sum(
            r["stopped_by"] == "ei" and r["trials"] <= EARLY_STOP_TRIALS for r in mine
        ),
        "degenerate_fits": int(sum(r["degenerate_fits"] or 0 for r in mine)),
        "early_stop_hyperparameters": [
            {k: _shortest(r.get(f"final_{k}")) for k in HYPERPARAMETERS}
            for r in mine
            if r["stopped_by"] == "ei" and r["trials"] <= EARLY_STOP_TRIALS
        ],
        **{
            f"{key}t{p}": summarise_counts([r[f"{key}t{p}"] for r in mine])
            for key in ("", "clear_")
            for p in PERCENTS
        },
        "paper": dict(zip(("trials", "t5", "t10", "t20"), PAPER_TABLE1[object_name], strict=True)),
        "boundary_share_first_20": float(np.mean([r["boundary_share_first_20"] for r in mine])),
        "global_max": truth["max"],
        "max_palm_clear": truth["max_palm_clear"],
    }
