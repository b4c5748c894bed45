"""Summaries of incumbent curves and the verdict of one method against another.

For a method on one object, with S seeds of n trials: C[s, k] = incumbent quality after
trial k+1 (:func:`graspbo.experiments.incumbent.incumbent_quality`). Per seed, the area
A_s = mean_k C[s, k] (higher = better earlier) and the final value C[s, n-1].

Verdict of A against B: two-sided Mann-Whitney U test on the per-seed areas (and, apart,
on the final values); "better" or "worse" when p < 0.05, else "no clear difference".
Seeds are not paired: only the noise sequence is shared, the methods choose different
points.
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

__all__ = [
    "ALPHA",
    "boundary_share",
    "curve_matrix",
    "picked_curve_matrix",
    "summarise_curves",
    "summarise_method",
    "verdict",
]

ALPHA = 0.05
# Trials at a face of the box: the grasp spaces end out of the hand's reach on purpose, so
# a face is a place where nothing is touched (offset) or the palm starts on the object.
BOUNDARY_TRIALS = 20
BOUNDARY_TOL = 0.01
Array = NDArray[np.float64]


def curve_matrix(observed: Array, noise_free: Array, before: float = np.nan) -> Array:
    """C[s, k] for every seed (rows); ``before``: C until a run's first evaluated trial."""
    return np.vstack(
        [incumbent_quality(y, q, before) for y, q in zip(observed, noise_free, strict=True)]
    )


def picked_curve_matrix(
    noise_free: Array, picks: NDArray[np.int64], before: float = np.nan
) -> Array:
    """C[s, k] when the run reports trial ``picks[s, k]`` after trial k+1 (its noise-free
    quality), e.g. the observed point with the best posterior mean; ``before`` where it
    reports none yet (pick -1: no trial evaluated)."""
    picked = np.take_along_axis(np.asarray(noise_free, dtype=float), np.maximum(picks, 0), axis=1)
    return np.where(picks < 0, before, picked)


def summarise_curves(C: Array) -> dict[str, Any]:
    """Seeds, trials, and the mean and sd over seeds of the curve area and of the incumbent
    at the last trial."""
    area = C.mean(axis=1)
    return {
        "seeds": int(C.shape[0]),
        "trials": int(C.shape[1]),
        "final_mean": float(C[:, -1].mean()),
        "final_sd": float(C[:, -1].std(ddof=1)) if C.shape[0] > 1 else 0.0,
        "area_mean": float(area.mean()),
        "area_sd": float(area.std(ddof=1)) if C.shape[0] > 1 else 0.0,
    }


def summarise_method(C: Array, truth: dict[str, Any], percents: tuple[int, ...]) -> dict[str, Any]:
    """:func:`summarise_curves` and, per percentage, the trials to within it of the maxima."""
    out = summarise_curves(C)
    for key, maximum in (("", truth["max"]), ("clear_", truth["max_palm_clear"])):
        for p in percents:
            level = threshold(maximum, truth["min"], p)
            out[f"{key}t{p}"] = summarise_counts([trials_to_within(c, level) for c in C])
    return out


def _test(a: Array, b: Array) -> dict[str, Any]:
    from scipy.stats import mannwhitneyu

    # A seed whose value is undefined (NaN: every closing it was scored by failed) is left
    # out; with none left on a side there is nothing to tell apart.
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    same = a.size and b.size and np.allclose(a, a[0]) and np.allclose(b, b[0])
    if a.size == 0 or b.size == 0 or (same and np.isclose(a[0], b[0])):
        p = 1.0
    else:
        p = float(mannwhitneyu(a, b, alternative="two-sided").pvalue)
        p = 1.0 if np.isnan(p) else p
    if p < ALPHA:
        result = "better" if np.median(a) > np.median(b) else "worse"
    else:
        result = "no clear difference"
    a_mean = float(a.mean()) if a.size else float("nan")
    b_mean = float(b.mean()) if b.size else float("nan")
    return {"p": p, "result": result, "a_mean": a_mean, "b_mean": b_mean}


def verdict(C_a: Array, C_b: Array) -> dict[str, Any]:
    """Is method A better than B on this object: on the per-seed curve areas (how early)
    and on the per-seed final incumbent quality (where the runs end)?"""
    return {
        **_test(C_a.mean(axis=1), C_b.mean(axis=1)),
        "final": _test(C_a[:, -1], C_b[:, -1]),
    }


def boundary_share(
    units: Array, first: int = BOUNDARY_TRIALS, tol: float = BOUNDARY_TOL, near_only: bool = False
) -> float:
    """Share of the first ``first`` trials (of every run: units is (runs, trials, d)) with a
    coordinate within ``tol`` of the unit box's faces; ``near_only``: of the face
    ``distance_m = 0`` alone (the grasp spaces' first coordinate: the palm starts on the
    bounding plane, where most objects' best grasp lies)."""
    head = np.asarray(units, dtype=float)[:, :first]
    if near_only:
        return float((head[..., 0] < tol).mean())
    on_face = np.any((head < tol) | (head > 1.0 - tol), axis=-1)
    return float(on_face.mean())
