"""Incumbent-quality curves, mean ± sd over seeds, like the paper's Figs 10-12."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from graspbo.experiments.searchers import LABELS

__all__ = ["plot_curves"]

COLOURS = {
    "bo": "black",
    "random": "tab:red",
    "skopt_gp": "tab:blue",
    "optuna_tpe": "tab:green",
    "optuna_gp": "tab:purple",
}


def _panel(ax: Any, object_name: str, methods: dict[str, NDArray[np.float64]], truth: dict) -> None:
    lows = []
    for method, C in methods.items():
        k = np.arange(1, C.shape[1] + 1)
        mean = C.mean(axis=0)
        sd = C.std(axis=0, ddof=1) if C.shape[0] > 1 else np.zeros_like(mean)
        colour = COLOURS.get(method, "tab:gray")
        ax.plot(k, mean, color=colour, lw=1.6, label=f"{LABELS.get(method, method)} ({C.shape[0]})")
        ax.fill_between(k, mean - sd, mean + sd, color=colour, alpha=0.15, lw=0)
        lows.append(float(np.min((mean - sd)[min(4, C.shape[1] - 1) :])))
    ax.axhline(truth["max"], color="0.3", ls="--", lw=0.9, label="global max Q* (scan)")
    ax.axhline(0.95 * truth["max"], color="0.3", ls=":", lw=0.9, label="95 % of Q*")
    ax.axhline(
        truth["max_palm_clear"],
        color="tab:orange",
        ls="-.",
        lw=0.9,
        label="max with the palm clear",
    )
    low = min([*lows, truth["max_palm_clear"]])
    high = truth["max"]
    pad = 0.08 * (high - low)
    ax.set_ylim(low - pad, high + pad)
    ax.set_title(object_name.replace("_", " "))
    ax.set_xlabel("trial")
    ax.set_ylabel("incumbent quality (noise-free)")
    ax.grid(alpha=0.3)


def plot_curves(
    panels: dict[str, dict[str, NDArray[np.float64]]], truth: dict[str, Any], path: Path, title: str
) -> None:
    """One panel per object; ``panels[object][method]`` = C (seeds x trials)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(panels)
    cols = 1 if n == 1 else 4
    rows = (n + 1 + cols - 1) // cols if n > 1 else 1
    size = (6.4, 4.6) if n == 1 else (4.2 * cols, 3.4 * rows)
    fig, axes = plt.subplots(rows, cols, figsize=size, dpi=100, squeeze=False)
    for ax, (object_name, methods) in zip(axes.flat, panels.items(), strict=False):
        _panel(ax, object_name, methods, truth[object_name])
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if n == 1:
        axes.flat[0].legend(handles, labels, fontsize=7, loc="lower right")
    else:
        for ax in list(axes.flat)[n:]:
            ax.axis("off")
        axes.flat[n].legend(handles, labels, fontsize=8, loc="center")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
