"""Summaries of incumbent curves and the verdict of one method against another.

For a method on one object, with S seeds of n trials: C[s, k] = incumbent quality after
trial k+1 (:func:`graspbo.experiments.incumbent.incumbent_quality`). Per seed, the area
A_s = mean_k C[s, k] (higher = better earlier) and the final value C[s, n-1].

Verdict of A against B: two-sided Mann-Whitney U test on the per-seed areas; "better" or
"worse" when p < 0.05, else "no clear difference". Seeds are not paired: only the noise
sequence is shared, the methods choose different points.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from graspbo.experiments.incumbent import (
    incumbent_quality,
    summarise_counts,
    threshold,
    trials_to_within,
)

__all__ = ["ALPHA", "curve_matrix", "summarise_method", "verdict"]

ALPHA = 0.05
Array = NDArray[np.float64]


def curve_matrix(observed: Array, noise_free: Array) -> Array:
    """C[s, k] for every seed (rows)."""
    return np.vstack([incumbent_quality(y, q) for y, q in zip(observed, noise_free, strict=True)])


def summarise_method(C: Array, truth: dict[str, Any], percents: tuple[int, ...]) -> dict[str, Any]:
    area = C.mean(axis=1)
    out: dict[str, Any] = {
        "seeds": int(C.shape[0]),
        "trials": int(C.shape[1]),
        "final_mean": float(C[:, -1].mean()),
        "final_sd": float(C[:, -1].std(ddof=1)) if C.shape[0] > 1 else 0.0,
        "area_mean": float(area.mean()),
        "area_sd": float(area.std(ddof=1)) if C.shape[0] > 1 else 0.0,
    }
    for key, maximum in (("", truth["max"]), ("clear_", truth["max_palm_clear"])):
        for p in percents:
            level = threshold(maximum, truth["min"], p)
            out[f"{key}t{p}"] = summarise_counts([trials_to_within(c, level) for c in C])
    return out


def verdict(C_a: Array, C_b: Array) -> dict[str, Any]:
    """Is method A better than B on this object (per-seed curve areas)?"""
    from scipy.stats import mannwhitneyu

    a, b = C_a.mean(axis=1), C_b.mean(axis=1)
    if np.allclose(a, a[0]) and np.allclose(b, b[0]) and np.isclose(a[0], b[0]):
        return {
            "p": 1.0,
            "result": "no clear difference",
            "a_mean": float(a.mean()),
            "b_mean": float(b.mean()),
        }
    p = float(mannwhitneyu(a, b, alternative="two-sided").pvalue)
    if p < ALPHA:
        result = "better" if np.median(a) > np.median(b) else "worse"
    else:
        result = "no clear difference"
    return {"p": p, "result": result, "a_mean": float(a.mean()), "b_mean": float(b.mean())}
