"""Figures of the robust experiment: robust-quality curves (like the paper's Figs 10-12 with
robust quality on the y axis) and the noise-free and robust maps with the reported grasps."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["plot_maps", "plot_robust_curves"]

Array = NDArray[np.float64]
STYLE = {
    "random": ("tab:red", "-", "random search"),
    "bo": ("black", "-", "BO (best observation)"),
    "bo_posterior_mean": ("0.45", "--", "BO (best posterior mean)"),
    "ubo": ("tab:blue", "-", "unscented BO (best unscented mean)"),
}
# Quality below this is a grasp that touches little or nothing (a distance, not an epsilon);
# the maps' colour scale stops there so that the force-closure range stays readable.
MAP_FLOOR = -0.6


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_robust_curves(
    panels: dict[str, dict[str, Array]], references: dict[str, float], path: Path, title: str
) -> None:
    """One panel per object; ``panels[object][method]`` = robust quality (seeds x trials) of
    the grasp reported after each trial; ``references[object]``: the robust map's best."""
    plt = _pyplot()
    n = len(panels)
    cols = min(4, n + 1)
    rows = -(-(n + 1) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), dpi=100, squeeze=False)
    for ax, (object_name, methods) in zip(axes.flat, panels.items(), strict=False):
        lows = []
        for method, C in methods.items():
            colour, line, label = STYLE[method]
            k = np.arange(1, C.shape[1] + 1)
            mean = np.nanmean(C, axis=0)
            sd = np.nanstd(C, axis=0, ddof=1) if C.shape[0] > 1 else np.zeros_like(mean)
            ax.plot(k, mean, color=colour, ls=line, lw=1.5, label=f"{label} ({C.shape[0]})")
            if method != "bo_posterior_mean":
                ax.fill_between(k, mean - sd, mean + sd, color=colour, alpha=0.12, lw=0)
            lows.append(float(np.nanmin(mean[min(9, C.shape[1] - 1) :])))
        if object_name in references:
            ax.axhline(
                references[object_name], color="tab:orange", ls="-.", lw=0.9,
                label="best of the robust map",
            )  # fmt: skip
        top = max(
            [float(np.nanmax(np.nanmean(C, axis=0))) for C in methods.values()]
            + [references.get(object_name, -np.inf)]
        )
        low = min(lows)
        ax.set_ylim(low - 0.3 * (top - low) - 1e-3, top + 0.15 * (top - low) + 1e-3)
        ax.set_title(object_name.replace("_", " "))
        ax.set_xlabel("trial")
        ax.set_ylabel("robust quality of the reported grasp")
        ax.grid(alpha=0.3)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    axes.flat[n].legend(handles, labels, fontsize=8, loc="center")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_maps(
    maps: dict[str, dict[str, Any]], reported: dict[str, dict[str, Array]], path: Path, title: str
) -> None:
    """Per object (columns) the noise-free map (top) and the robust mean map (bottom) with the
    grasp each run reported at its last trial (``reported[method][object]``: unit points)."""
    from matplotlib.colors import TwoSlopeNorm

    plt = _pyplot()
    names = list(maps)
    fig, axes = plt.subplots(2, len(names), figsize=(2.9 * len(names), 5.6), dpi=100, squeeze=False)
    marks = {"bo": ("x", "white", "BO"), "ubo": ("o", "tab:cyan", "UBO")}
    for col, name in enumerate(names):
        data = maps[name]
        x, y = data["axis_distance_m"] * 1000, data["axis_offset_m"] * 1000
        extent = (x[0], x[-1], y[0], y[-1])
        top = max(float(data["quality"].max()), 1e-3)
        norm = TwoSlopeNorm(vcenter=0.0, vmin=MAP_FLOOR, vmax=top)
        for row, key in enumerate(("quality", "robust_mean")):
            ax = axes[row, col]
            image = ax.imshow(
                np.clip(data[key].T, MAP_FLOOR, None), origin="lower", extent=extent,
                aspect="auto", interpolation="nearest", cmap="viridis", norm=norm,
            )  # fmt: skip
            for method, (marker, colour, label) in marks.items():
                u = reported[method][name]
                ax.scatter(
                    x[0] + u[:, 0] * (x[-1] - x[0]), y[0] + u[:, 1] * (y[-1] - y[0]),
                    marker=marker, s=16, c=colour, lw=0.9,
                    edgecolors="black" if marker == "o" else None, label=label,
                )  # fmt: skip
            ax.set_title(
                f"{name.replace('_', ' ')}: {'noise-free' if row == 0 else 'robust mean'}",
                fontsize=8,
            )
            if row == 1:
                ax.set_xlabel("distance (mm)", fontsize=7)
            ax.set_ylabel("offset (mm)", fontsize=7)
            ax.tick_params(labelsize=6)
        bar = fig.colorbar(image, ax=axes[:, col], location="bottom", shrink=0.8, aspect=25)
        bar.ax.tick_params(labelsize=6)
        bar.set_label(f"quality (clipped at {MAP_FLOOR})", fontsize=7)
    axes[0, 0].legend(fontsize=6, loc="upper right")
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
