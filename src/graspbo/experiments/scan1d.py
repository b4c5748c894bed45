"""Experiment 2, the paper's Figs 5-6: 1-D BO along the approach axis, up to the stop rule.

The grasp parameter is ``distance_m`` alone (offset 0), observations are noise-free, the
grasper the plan's (``--physics``: a dynamic closing that does not come to rest is a failed
trial, and a gap in the scan). Two
starts, given to the optimiser as its first trial (``Optimizer.add_trial``):

* sphere: a sample that does not touch the object (90 % of the way to the far bound, checked
  to have no contact and no collision), the paper's worst start;
* star prism: the maximum of the dense 1-D scan, the paper's best start.

After every trial the GP (``Optimizer.model()``) is read on a grid: mean and +-2 sd of the
latent quality and EI_xi (eqs. 10-11, 17-18), converted from the GP's standardised units
back to quality (mean m + s mu, sd s sqrt(Sigma), EI s EI; m and s the mean and sd of the
observations). The panels show a few of these states up to the one at which EI was spent.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from graspbo_common.errors import GraspboError
from graspbo_common.objects import grasp_space
from numpy.typing import NDArray

from graspbo.experiments.files import write_json
from graspbo.experiments.settings import Plan

__all__ = ["run_scan1d"]

Array = NDArray[np.float64]
SCAN1D_DIR = "scan1d"
CASES = (
    ("sphere", "no_contact", "Fig. 5: sphere, start that does not touch the object"),
    ("star_prism", "best", "Fig. 6: star prism, start at a maximum"),
)
START_FRACTION = 0.9


@dataclass(frozen=True)
class Snapshot:
    """The model after ``n`` trials: samples, posterior and EI on the grid (quality units)."""

    n: int
    x_m: Array
    y: Array
    mean: Array
    sd: Array
    ei: Array
    next_x_m: float | None


def _snapshot(opt: Any, grid_unit: Array, grid_m: Array) -> tuple[Array, Array, Array]:
    from graspbo_optimizer.expected_improvement import expected_improvement, exploration_margin

    gp = opt.model()
    _, m, s = opt.standardised()
    mean, var = gp.posterior(grid_unit.reshape(-1, 1))
    cfg = opt.config
    xi = exploration_margin(cfg.xi_mode, gp.quadratic_form(), gp.n, cfg.xi_fixed)
    ei = expected_improvement(mean, var, float(gp.F.max()), xi)
    return m + s * mean, s * np.sqrt(var), s * ei


def bo_1d(
    sim: Any, object_name: str, x0_m: float, max_trials: int, grid_m: Array, physics: str
) -> dict:
    """Run 1-D BO from ``x0_m`` until the stop rule; every model state on ``grid_m``. A
    closing that does not come to rest is a failed trial, as in a run."""
    from graspbo_optimizer.optimizer import Optimizer
    from graspbo_worker.simulator import EvaluationError

    space = grasp_space(object_name, 1)
    name = space.names[0]
    grid_unit = (grid_m - space.parameters[0].low) / (
        space.parameters[0].high - space.parameters[0].low
    )

    def quality(x_m: float) -> float:
        return float(sim.evaluate(object_name, {name: x_m}, physics=physics).quality)

    opt = Optimizer(space, "bo", seed=0)
    opt.add_trial({name: x0_m}, quality(x0_m))
    snapshots: list[Snapshot] = []
    while True:
        reason = opt.stop_reason(max_trials)
        mean, sd, ei = _snapshot(opt, grid_unit, grid_m)
        done = [r for r in opt.trials if r.state == "complete"]
        x = np.array([r.params[name] for r in done])
        y = np.array([r.value for r in done], dtype=float)
        trial = None if reason is not None else opt.ask()
        snapshots.append(
            Snapshot(len(done), x, y, mean, sd, ei, None if trial is None else trial.params[name])
        )
        if trial is None:
            return {"stopped_by": reason, "snapshots": snapshots, "optimizer": opt}
        try:
            opt.tell(trial.trial, quality(trial.params[name]))
        except EvaluationError as exc:
            opt.tell_failed(trial.trial, str(exc))


def pick_panels(n_snapshots: int) -> list[int]:
    """Six states: the start, the next two, two in between and the last (the stop)."""
    last = n_snapshots - 1
    picks = {0, 1, 2, round(last / 3), round(2 * last / 3), last}
    return sorted(p for p in picks if 0 <= p <= last)


def plot_panels(
    title: str, grid_m: Array, truth: Array, snapshots: list[Snapshot], stopped_by: str, path: Path
) -> list[int]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = pick_panels(len(snapshots))
    rows = (len(panels) + 2) // 3
    fig, axes = plt.subplots(rows, 3, figsize=(13, 3.6 * rows), dpi=100, squeeze=False)
    x_mm = grid_m * 1000
    for ax, k in zip(axes.flat, panels, strict=False):
        s = snapshots[k]
        ax.plot(x_mm, truth, color="0.75", lw=1.0, label="noise-free scan")
        ax.plot(x_mm, s.mean, color="tab:red", lw=1.5, label="GP mean")
        ax.plot(x_mm, s.mean + 2 * s.sd, color="tab:red", lw=0.8, ls="--", label="±2σ")
        ax.plot(x_mm, s.mean - 2 * s.sd, color="tab:red", lw=0.8, ls="--")
        ax.plot(s.x_m * 1000, s.y, "o", color="tab:red", ms=4, mec="k", mew=0.4, label="trials")
        if s.next_x_m is not None:
            ax.axvline(s.next_x_m * 1000, color="tab:blue", lw=0.8, ls=":", label="next trial")
        low, high = float(np.nanmin(truth)), float(np.nanmax(truth))
        pad = 0.15 * (high - low)
        ax.set_ylim(low - pad, high + pad)
        ax.set_xlabel("distance_m (mm)")
        ax.set_ylabel("grasp quality")
        twin = ax.twinx()
        twin.plot(x_mm, s.ei, color="tab:blue", lw=1.2, label="EI")
        twin.set_ylim(0, max(float(s.ei.max()), 1e-12) * 1.1)
        twin.set_ylabel("EI (quality units)", color="tab:blue")
        twin.tick_params(axis="y", colors="tab:blue")
        twin.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
        state = "stop: EI spent" if s.next_x_m is None and stopped_by == "ei" else ""
        if s.next_x_m is None and stopped_by == "budget":
            state = "stop: trial budget"
        ax.set_title(f"after {s.n} trial{'s' if s.n > 1 else ''} {state}".strip(), fontsize=10)
        if k == panels[0]:
            lines = ax.get_legend_handles_labels()
            twin_lines = twin.get_legend_handles_labels()
            ax.legend(lines[0] + twin_lines[0], lines[1] + twin_lines[1], fontsize=7, loc="best")
    for ax in list(axes.flat)[len(panels) :]:
        ax.axis("off")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return [snapshots[k].n for k in panels]


def start_point(object_name: str, case: str, grid_m: Array, scan: Any) -> float:
    if case == "best":
        return float(grid_m[int(np.nanargmax(scan.quality))])
    space = grasp_space(object_name, 1)
    p = space.parameters[0]
    return p.low + START_FRACTION * (p.high - p.low)


def run_scan1d(out: Path, plan: Plan, command: str) -> dict[str, Any]:
    from graspbo_worker.scan import scan
    from graspbo_worker.simulator import GraspSimulator

    folder = out / SCAN1D_DIR
    folder.mkdir(parents=True, exist_ok=True)
    record: dict[str, Any] = {"command": command, "physics": plan.physics, "cases": {}}
    with GraspSimulator() as sim:
        for object_name, case, title in CASES:
            reference = scan(
                object_name, grid=plan.scan1d_grid, dims=1, workers=1, physics=plan.physics
            )
            grid_m = reference.axes[0]
            x0 = start_point(object_name, case, grid_m, reference)
            start = sim.evaluate(object_name, {"distance_m": x0}, physics=plan.physics)
            if case == "no_contact" and (start.n_contacts or start.collision):
                raise GraspboError(
                    f"the {object_name} start at distance_m={x0:.4f} touches the object: "
                    "expected a start past the open fingertips' reach"
                )
            run = bo_1d(sim, object_name, x0, plan.scan1d_max_trials, grid_m, plan.physics)
            snapshots: list[Snapshot] = run["snapshots"]
            png = folder / f"{object_name}_1d.png"
            shown = plot_panels(title, grid_m, reference.quality, snapshots, run["stopped_by"], png)
            last = snapshots[-1]
            np.savez_compressed(
                folder / f"{object_name}_1d.npz",
                grid_m=grid_m,
                scan_quality=reference.quality,
                x_m=last.x_m,
                y=last.y,
                command=np.array(command),
            )
            best = int(np.argmax(last.y))
            record["cases"][object_name] = {
                "case": case,
                "title": title,
                "start_m": x0,
                "start_quality": float(start.quality),
                "start_contacts": start.n_contacts,
                "stopped_by": run["stopped_by"],
                "trials": int(last.n),
                "panels_after_trials": shown,
                "best_m": float(last.x_m[best]),
                "best_quality": float(last.y[best]),
                "scan_max": float(np.nanmax(reference.quality)),
                "scan_argmax_m": float(grid_m[int(np.nanargmax(reference.quality))]),
                "samples_m": [float(v) for v in last.x_m],
                "png": f"{SCAN1D_DIR}/{png.name}",
            }
    write_json(folder / "scan1d.json", record)
    return record
