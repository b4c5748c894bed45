"""Dense grid scans of the grasp quality (the paper's Figs 5-9 without the optimiser).

A scan evaluates every point of a regular grid over the 1-D or 2-D grasp space, spread
over worker processes started with the ``spawn`` context (PyBullet is not fork-safe), each
with its own :class:`GraspSimulator`. Rows of the grid are handed out in chunks so the
processes stay busy; the result keeps the grid axes next to the values.

A robust scan (``robust`` = N executions) adds at every point the robust quality of the
grasp (:meth:`GraspSimulator.robust_quality`: mean and 10th percentile over N executions
with the pose noise, the same N pose errors at every point).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from graspbo_common.mesh_object import MeshObject, object_name
from graspbo_common.objects import grasp_space
from numpy.typing import NDArray

__all__ = ["Robust", "RobustSettings", "ScanResult", "plot_scan", "scan"]


@dataclass(frozen=True)
class Robust:
    """Robust quality maps (the shape of the scan) and how they were made."""

    mean: NDArray[np.float64]
    p10: NDArray[np.float64]
    executions: int
    position_m: float
    rotation_rad: float
    seed: int


@dataclass(frozen=True)
class RobustSettings:
    executions: int
    position_m: float
    rotation_rad: float
    seed: int = 0


@dataclass(frozen=True)
class ScanResult:
    """``quality[i, j]`` at ``axes[0][i]``, ``axes[1][j]`` (1-D: ``quality[i]``)."""

    object_name: str
    names: tuple[str, ...]
    axes: tuple[NDArray[np.float64], ...]
    quality: NDArray[np.float64]
    force_closure: NDArray[np.bool_]
    collision: NDArray[np.bool_]
    n_contacts: NDArray[np.int64]
    seconds: float
    workers: int
    closure: str = "rigid"
    physics: str = "kinematic"
    procedure: str = "place"
    touch_m: float = 3e-4
    robust: Robust | None = None
    hand: str = "barrett"
    # With the lift-and-shake test (dynamic physics): 1 where it held the object, 0 where it
    # did not, NaN where the closing failed.
    held: NDArray[np.float64] | None = None

    def save(self, path: Path) -> None:
        arrays: dict[str, Any] = {
            "object": np.array(self.object_name),
            "names": np.array(self.names),
            "quality": self.quality,
            "force_closure": self.force_closure,
            "collision": self.collision,
            "n_contacts": self.n_contacts,
            "seconds": np.array(self.seconds),
            "workers": np.array(self.workers),
            "closure": np.array(self.closure),
            "physics": np.array(self.physics),
            "procedure": np.array(self.procedure),
            "touch_m": np.array(self.touch_m),
            "hand": np.array(self.hand),
        }
        if self.held is not None:
            arrays["held"] = self.held
        for name, axis in zip(self.names, self.axes, strict=True):
            arrays[f"axis_{name}"] = axis
        if self.robust is not None:
            r = self.robust
            arrays |= {
                "robust_mean": r.mean,
                "robust_p10": r.p10,
                "robust_executions": np.array(r.executions),
                "robust_noise_position_m": np.array(r.position_m),
                "robust_noise_rotation_rad": np.array(r.rotation_rad),
                "robust_seed": np.array(r.seed),
            }
        np.savez_compressed(path, **arrays)


_SIMULATOR: Any = None
_OBJECT: str | MeshObject = ""


def _init_worker(assets_dir: str | None, obj: str | MeshObject) -> None:
    # The object comes once per process: a user's mesh is ~1 MB to pickle, per chunk it
    # would be sent a hundred times.
    global _SIMULATOR, _OBJECT
    from graspbo_worker.simulator import GraspSimulator

    _SIMULATOR = GraspSimulator(Path(assets_dir) if assets_dir else None)
    _OBJECT = obj


def _evaluate_chunk(
    task: tuple[list[dict[str, float]], str, str, float, RobustSettings | None, str, str, bool],
) -> list[tuple[float, bool, bool, int, float, float, float]]:
    from graspbo_worker.pose import PoseNoise
    from graspbo_worker.simulator import EvaluationError

    points, closure, procedure, touch_m, robust, hand, physics, lift_test = task
    obj = _OBJECT
    out = []
    for params in points:
        try:
            o = _SIMULATOR.evaluate(
                obj, params, closure=closure, procedure=procedure, touch_m=touch_m, hand=hand,
                physics=physics, lift_test=lift_test,
            )  # fmt: skip
        except EvaluationError:
            # A dynamic closing that did not come to rest: no value at that point (NaN).
            nan = float("nan")
            out.append((nan, False, False, 0, nan, nan, nan))
            continue
        mean = p10 = float("nan")
        if robust is not None:
            try:
                r = _SIMULATOR.robust_quality(
                    obj, params, PoseNoise(robust.position_m, robust.rotation_rad, 0.0),
                    robust.executions, seed=robust.seed, closure=closure, procedure=procedure,
                    touch_m=touch_m, hand=hand, physics=physics,
                )  # fmt: skip
                mean, p10 = r.mean, r.p10
            except EvaluationError:
                pass  # one of its executions failed: no robust value here
        held = float("nan") if o.held is None else float(o.held)
        out.append((o.quality, o.force_closure, o.collision, o.n_contacts, mean, p10, held))
    return out


def _run_chunks(
    tasks: list[Any],
    workers: int,
    init: tuple[str | None, str | MeshObject],
    progress: Callable[[int], None] | None,
) -> list[list[Any]]:
    """Every chunk's rows, in order: here, or on ``workers`` spawned processes."""
    results: list[list[Any]] = []

    def done(rows: list[Any]) -> None:
        results.append(rows)
        if progress is not None:
            progress(sum(len(r) for r in results))

    if workers == 1:
        _init_worker(*init)
        for t in tasks:
            done(_evaluate_chunk(t))
        return results
    with mp.get_context("spawn").Pool(workers, initializer=_init_worker, initargs=init) as pool:
        for rows in pool.imap(_evaluate_chunk, tasks):
            done(rows)
    return results


def scan(
    obj: str | MeshObject,
    grid: int = 101,
    dims: int = 2,
    workers: int | None = None,
    assets_dir: Path | None = None,
    closure: str = "rigid",
    procedure: str = "place",
    touch_m: float = 3e-4,
    robust: RobustSettings | None = None,
    hand: str = "barrett",
    physics: str = "kinematic",
    lift_test: bool = False,
    progress: Callable[[int], None] | None = None,
) -> ScanResult:
    """Evaluate ``grid`` (per axis) points spanning ``grasp_space(obj, dims)`` for ``hand``
    (``obj``: a catalogue name or a user's mesh); ``robust``: each point's robust quality;
    ``progress`` is told how many points are done after every chunk."""
    space = grasp_space(obj, dims, hand=hand)
    axes = tuple(np.linspace(p.low, p.high, grid) for p in space.parameters)
    mesh = np.meshgrid(*axes, indexing="ij")
    flat = [
        {n: float(m.flat[k]) for n, m in zip(space.names, mesh, strict=True)}
        for k in range(mesh[0].size)
    ]
    workers = max(1, workers or os.cpu_count() or 1)
    chunk = max(1, min(grid, len(flat) // (8 * workers) or 1))
    tasks = [
        (flat[i : i + chunk], closure, procedure, touch_m, robust, hand, physics, lift_test)
        for i in range(0, len(flat), chunk)
    ]
    start = time.perf_counter()
    init = (str(assets_dir) if assets_dir else None, obj)
    results = _run_chunks(tasks, workers, init, progress)
    seconds = time.perf_counter() - start
    rows = [r for chunk_rows in results for r in chunk_rows]
    shape = mesh[0].shape
    maps = None if robust is None else _robust_maps(rows, shape, robust)
    return ScanResult(
        object_name=object_name(obj),
        names=space.names,
        axes=axes,
        quality=np.array([r[0] for r in rows]).reshape(shape),
        force_closure=np.array([r[1] for r in rows]).reshape(shape),
        collision=np.array([r[2] for r in rows]).reshape(shape),
        n_contacts=np.array([r[3] for r in rows], dtype=np.int64).reshape(shape),
        seconds=seconds,
        workers=workers,
        closure=closure,
        physics=physics,
        procedure=procedure,
        touch_m=touch_m,
        robust=maps,
        hand=hand,
        held=np.array([r[6] for r in rows]).reshape(shape) if lift_test else None,
    )


def _robust_maps(rows: list[Any], shape: tuple[int, ...], robust: RobustSettings) -> Robust:
    """The robust mean and 10th percentile of every point (row fields 4 and 5)."""
    return Robust(
        mean=np.array([r[4] for r in rows]).reshape(shape),
        p10=np.array([r[5] for r in rows]).reshape(shape),
        executions=robust.executions,
        position_m=robust.position_m,
        rotation_rad=robust.rotation_rad,
        seed=robust.seed,
    )


def plot_scan(result: ScanResult, path: Path) -> None:
    """A heat map like the paper's Figs 7-9 (2-D) or a quality curve (1-D), as PNG; a robust
    scan draws its robust mean beside the noise-free map (2-D) or over the curve (1-D)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    title = (
        f"{result.object_name}: {result.quality.size} grasps ({result.procedure}, {result.closure})"
    )
    if result.hand != "barrett":  # one closing: the procedure says how the hand got there
        title = (
            f"{result.object_name}, {result.hand} hand: {result.quality.size} grasps "
            f"({result.procedure})"
        )
    robust = result.robust
    if len(result.names) == 1:
        fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=110)
        _curve(ax, result)
        ax.set_title(title)
    elif robust is None:
        fig, ax = plt.subplots(figsize=(6.4, 4.8), dpi=110)
        _heat_map(fig, ax, result, result.quality)
        ax.set_title(title)
    else:
        fig, (left, right) = plt.subplots(1, 2, figsize=(12.4, 4.8), dpi=110)
        _heat_map(fig, left, result, result.quality)
        left.set_title(f"{title}: noise-free")
        _heat_map(fig, right, result, robust.mean)
        right.set_title(f"robust: mean of {robust.executions} executions, {_noise_text(robust)}")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _noise_text(robust: Robust) -> str:
    return f"{robust.position_m * 1000:g} mm / {robust.rotation_rad:g} rad"


def _curve(ax: Any, result: ScanResult) -> None:
    x = result.axes[0] * 1000
    ax.plot(x, result.quality, color="tab:red", lw=1.5, label="noise-free")
    if result.robust is not None:
        r = result.robust
        ax.plot(x, r.mean, color="tab:blue", lw=1.2, label=f"robust mean ({_noise_text(r)})")
        ax.plot(x, r.p10, color="tab:blue", lw=0.8, ls="--", label="robust 10th percentile")
    ax.set_xlabel(f"{result.names[0]} (mm)")
    ax.set_ylabel("grasp quality")
    ax.fill_between(
        x,
        result.quality.min(),
        result.quality.max(),
        where=result.force_closure,
        color="tab:green",
        alpha=0.15,
        label="force closure",
    )
    ax.legend(loc="best")


def _heat_map(fig: Any, ax: Any, result: ScanResult, values: NDArray[np.float64]) -> None:
    from graspbo_worker.quality import TOUCH_BOUND

    x, y = result.axes[0] * 1000, result.axes[1] * 1000
    extent = (x[0], x[-1], y[0], y[-1])
    q = values.T
    touching = q >= -TOUCH_BOUND
    missing = ~touching
    style = {"origin": "lower", "extent": extent, "aspect": "auto", "interpolation": "nearest"}
    # Touching grasps on a colour scale, grasps that touch nothing in greys (darker =
    # farther); start poses that had to be backed off are outlined in red.
    if missing.any():
        ax.imshow(np.ma.masked_where(~missing, q), cmap="Greys_r", vmin=-2.6, vmax=-1.2, **style)
    if touching.any():
        from matplotlib.colors import TwoSlopeNorm

        # Force closure (Q > 0) gets the upper half of the colour scale however small
        # epsilon is next to the distances of the grasps that are not force closure.
        low = float(q[touching].min())
        high = max(float(q[touching].max()), 1e-3)
        norm = TwoSlopeNorm(vcenter=0.0, vmin=min(low, -1e-3), vmax=high)
        image = ax.imshow(np.ma.masked_where(~touching, q), cmap="viridis", norm=norm, **style)
        fig.colorbar(image, ax=ax, label="quality (+ε force closure, −distance otherwise)")
    if result.collision.any():
        ax.contour(
            x, y, result.collision.T.astype(float), levels=[0.5], colors="red", linewidths=0.8
        )
    if result.force_closure.any():
        ax.contour(
            x,
            y,
            result.force_closure.T.astype(float),
            levels=[0.5],
            colors="white",
            linewidths=0.7,
        )
    ax.set_xlabel(f"{result.names[0]} (mm)")
    ax.set_ylabel(f"{result.names[1]} (mm)")
    ax.text(
        0.99,
        0.01,
        "grey: no contact   red: start pose backed off   white: force-closure edge",
        transform=ax.transAxes,
        ha="right",
        va="bottom",
        fontsize=6.5,
        color="black",
        bbox={"facecolor": "white", "alpha": 0.7, "lw": 0},
    )
