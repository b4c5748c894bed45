"""The measures every experiment reports, as pure functions on arrays.

Notation (one run, n trials in the order they completed):

    y: (n,)    observed (noisy) quality of each trial
    q: (n,)    noise-free quality of each trial's commanded grasp
    Q*         global maximum: the maximum of the dense noise-free scan
    Q_min      its minimum

* Incumbent after trial k: the trial the optimiser reports as best, i_k = argmax_{j <= k} y_j
  (the earliest on ties; failed trials, y NaN, left out). Its quality: c_k = q[i_k]; before
  the first evaluated trial, the experiment's stand-in (the map's minimum Q_min: no grasp
  yet is as bad as the worst one).
* Threshold of "within p %": t_p = (1 - p/100) Q* when Q* > 0; for Q* <= 0 the ratio means
  nothing (it would ask for more than the maximum), so the gap is measured against the
  scan's range: t_p = Q* - (p/100) (Q* - Q_min).
* Trials to p %: the smallest k (1-based) with c_k >= t_p; None if the run never got there
  (a censored count: it is larger than the run's length).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "censored_quantile",
    "incumbent_quality",
    "summarise_counts",
    "threshold",
    "trials_to_within",
]

Array = NDArray[np.float64]


def incumbent_quality(
    observed: Sequence[float], noise_free: Sequence[float], before: float = math.nan
) -> Array:
    """c_k = q[argmax_{j <= k} y_j], the earliest index on ties; shape (n,). A failed trial
    (y NaN) is never the incumbent; until a trial has been evaluated, c_k = ``before``."""
    y = np.asarray(observed, dtype=float)
    q = np.asarray(noise_free, dtype=float)
    if y.shape != q.shape or y.ndim != 1:
        raise ValueError(f"observed {y.shape} and noise_free {q.shape} must be equal 1-D shapes")
    out = np.empty_like(q)
    best = -math.inf
    index = -1
    for k, value in enumerate(y):
        if value > best:
            best, index = value, k
        out[k] = q[index] if index >= 0 else before
    return out


def threshold(global_max: float, global_min: float, percent: float) -> float:
    """t_p = (1 - p/100) Q* for Q* > 0, else Q* - (p/100)(Q* - Q_min)."""
    if global_max > 0:
        return (1.0 - percent / 100.0) * global_max
    return global_max - (percent / 100.0) * (global_max - global_min)


def trials_to_within(incumbent: Sequence[float] | NDArray[np.float64], level: float) -> int | None:
    """The 1-based trial count at which the incumbent quality first reaches ``level``."""
    hits = np.flatnonzero(np.asarray(incumbent, dtype=float) >= level)
    return int(hits[0]) + 1 if hits.size else None


def censored_quantile(counts: Sequence[int | None], q: float) -> float:
    """Linear-interpolation quantile with censored counts (None) ranked above every number;
    inf when the quantile falls on or next to a censored one."""
    values = sorted(math.inf if c is None else float(c) for c in counts)
    if not values:
        return math.nan
    position = q * (len(values) - 1)
    lo, hi = math.floor(position), math.ceil(position)
    weight = position - lo
    if weight == 0:
        return values[lo]
    if math.isinf(values[hi]):
        return math.inf
    return values[lo] + weight * (values[hi] - values[lo])


def summarise_counts(counts: Sequence[int | None]) -> dict[str, float | int]:
    """Median and quartiles (inf where censored runs decide them) and how many reached it."""
    return {
        "median": censored_quantile(counts, 0.5),
        "q25": censored_quantile(counts, 0.25),
        "q75": censored_quantile(counts, 0.75),
        "reached": sum(c is not None for c in counts),
        "runs": len(counts),
    }
