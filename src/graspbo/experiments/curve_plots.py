"""Incumbent-quality curves, mean ± sd over seeds, like the paper's Figs 10-12."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from graspbo.experiments.searchers import LABELS

__all__ = ["Line", "plot_curves", "plot_curves_with_lines"]

COLOURS = {
    "bo": "black",
    "bo_ard": "tab:brown",
    "bo_isotropic": "tab:brown",
    "random": "tab:red",
    "skopt_gp": "tab:blue",
    "optuna_tpe": "tab:green",
    "optuna_gp": "tab:purple",
}


Line = tuple[float, str, str, str]  # a reference level: value, label, colour, line style


def _truth_lines(truth: dict[str, Any]) -> list[Line]:
    return [
        (truth["max"], "global max Q* (scan)", "0.3", "--"),
        (0.95 * truth["max"], "95 % of Q*", "0.3", ":"),
        (truth["max_palm_clear"], "max with the palm clear", "tab:orange", "-."),
    ]


def _panel(
    ax: Any,
    object_name: str,
    methods: dict[str, NDArray[np.float64]],
    lines: list[Line],
    span: tuple[float, float],
) -> None:
    """The methods' curves and the reference lines; the y axis shows ``span`` (low, high)
    and every curve's mean - sd after its first few trials."""
    lows = []
    for method, C in methods.items():
        k = np.arange(1, C.shape[1] + 1)
        mean = C.mean(axis=0)
        sd = C.std(axis=0, ddof=1) if C.shape[0] > 1 else np.zeros_like(mean)
        colour = COLOURS.get(method, "tab:gray")
        ax.plot(k, mean, color=colour, lw=1.6, label=f"{LABELS.get(method, method)} ({C.shape[0]})")
        ax.fill_between(k, mean - sd, mean + sd, color=colour, alpha=0.15, lw=0)
        lows.append(float(np.min((mean - sd)[min(4, C.shape[1] - 1) :])))
    for value, label, colour, style in lines:
        ax.axhline(value, color=colour, ls=style, lw=0.9, label=label)
    low, high = min([*lows, span[0]]), span[1]
    pad = 0.08 * (high - low)
    ax.set_ylim(low - pad, high + pad)
    ax.set_title(object_name.replace("_", " "))
    ax.set_xlabel("trial")
    ax.set_ylabel("incumbent quality (noise-free)")
    ax.grid(alpha=0.3)


def plot_curves(
    panels: dict[str, dict[str, NDArray[np.float64]]], truth: dict[str, Any], path: Path, title: str
) -> None:
    """One panel per object; ``panels[object][method]`` = C (seeds x trials), with the
    object's truth-scan levels."""
    lines = {o: _truth_lines(truth[o]) for o in panels}
    spans = {o: (truth[o]["max_palm_clear"], truth[o]["max"]) for o in panels}
    plot_curves_with_lines(panels, lines, spans, path, title)


def plot_curves_with_lines(
    panels: dict[str, dict[str, NDArray[np.float64]]],
    lines: dict[str, list[Line]],
    spans: dict[str, tuple[float, float]],
    path: Path,
    title: str,
) -> None:
    """:func:`plot_curves` with each panel's own reference levels and y span."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(panels)
    cols = 1 if n == 1 else 4
    rows = (n + 1 + cols - 1) // cols if n > 1 else 1
    size = (6.4, 4.6) if n == 1 else (4.2 * cols, 3.4 * rows)
    fig, axes = plt.subplots(rows, cols, figsize=size, dpi=100, squeeze=False)
    for ax, (object_name, methods) in zip(axes.flat, panels.items(), strict=False):
        _panel(ax, object_name, methods, lines[object_name], spans[object_name])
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
