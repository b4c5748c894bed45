"""DIRECT (DIviding RECTangles, Jones et al. 1993; Finkel's guide), paper eqs. (20)-(23).

Minimises ``f`` over the unit hypercube (eq. 20); the acquisition is maximised by handing
DIRECT ``-log EI``. Two implementations share one result type:

* :func:`direct_minimize` — graspbo's own. Each iteration selects the potentially optimal
  rectangles, then evaluates *all* their new centres ``c +- delta e_i`` as one batch, so the
  GP posterior costs one matrix solve per iteration instead of one per point.
* :func:`scipy_direct_minimize` — ``scipy.optimize.direct`` (one point per call), kept as the
  reference and selectable; ``bench/bench_optimizer.py`` compares both.

Notation::

    c_j: (d,)        centre of rectangle j            levels_j: (d,) int, side_i = 3^-levels_ji
    d_j              half diagonal of rectangle j: 1/2 sqrt(sum_i side_i^2)
    f_j = f(c_j)     f_min = min_j f_j

Rectangle j is potentially optimal (eqs. 22-23) when some K > 0 satisfies
``f_j - K d_j <= f_i - K d_i`` for all i and ``f_j - K d_j <= f_min - eps |f_min|``: these are
the vertices of the lower-right convex hull of the points (d_j, f_j) that pass the eps test.
Each one is trisected along its longest sides, the side whose better new centre
``w_i = min(f(c + delta e_i), f(c - delta e_i))`` (eq. 21) is lowest first, so that the best
values keep the largest rectangles. With ``locally_biased`` (DIRECT-L, Gablonsky) only one
rectangle per size is taken, which is also scipy's default.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["DirectResult", "direct_minimize", "scipy_direct_minimize"]

Array = NDArray[np.float64]
BatchFunction = Callable[[Array], Array]


@dataclass(frozen=True)
class DirectResult:
    """The best centre and every centre DIRECT evaluated (for picking alternatives)."""

    x: Array
    fun: float
    X: Array
    f: Array
    nfev: int
    nit: int


def _half_diagonal_table(dim: int, max_total: int) -> Array:
    """Half diagonals indexed by the sum t of a rectangle's levels.

    Trisecting only along the longest sides keeps every rectangle's levels within
    ``{k, k + 1}``, so t fixes them: ``d - t % d`` sides of ``3^-k`` and ``t % d`` sides of
    ``3^-(k+1)``, with ``k = t // d``. A table lookup also makes equal rectangles' sizes
    bit-identical, so they group exactly.
    """
    t = np.arange(max_total + 1)
    k, j = t // dim, t % dim
    return 0.5 * np.sqrt((dim - j) * 9.0**-k + j * 9.0 ** -(k + 1))


def _finite(values: Array) -> Array:
    # NaN and -inf cannot be placed on the convex hull (eqs. 22-23): rank them as the worst.
    return np.where(np.isnan(values) | (values == -np.inf), np.inf, values)


def _potentially_optimal(sizes: Array, f: Array, eps: float, locally_biased: bool) -> list[int]:
    order = np.lexsort((f, sizes))  # by size, then value
    sorted_sizes = sizes[order]
    change = np.empty(len(order), dtype=bool)
    change[0] = True
    np.not_equal(sorted_sizes[1:], sorted_sizes[:-1], out=change[1:])
    starts = np.flatnonzero(change)
    # The best rectangle of each size heads its group (sizes are bit-identical per group).
    # The hull walk is scalar work over a few dozen groups: plain floats are faster there.
    s = sorted_sizes[starts].tolist()
    g_min = f[order[starts]].tolist()
    f_min = float(f.min())
    # Start the hull at the largest size holding the global minimum.
    first = max(k for k, g in enumerate(g_min) if g <= f_min)
    hull: list[int] = []
    for k in range(first, len(s)):
        while len(hull) >= 2:
            a, b = hull[-2], hull[-1]
            # Drop b when it lies on or above the segment a -> k.
            cross = (s[b] - s[a]) * (g_min[k] - g_min[a]) - (g_min[b] - g_min[a]) * (s[k] - s[a])
            if cross <= 0:
                hull.pop()
            else:
                break
        hull.append(k)
    threshold = f_min - eps * abs(f_min)
    chosen: list[int] = []
    ends = [*starts[1:].tolist(), len(order)]
    for pos, k in enumerate(hull):
        if pos + 1 < len(hull):
            nxt = hull[pos + 1]
            slope = (g_min[nxt] - g_min[k]) / (s[nxt] - s[k])
            if g_min[k] - slope * s[k] > threshold:
                continue
        if locally_biased:
            chosen.append(int(order[starts[k]]))
        else:
            group = order[starts[k] : ends[k]]
            chosen.extend(int(j) for j in group if f[j] <= g_min[k])
    return chosen


def direct_minimize(
    func: BatchFunction,
    dim: int,
    maxfun: int,
    maxiter: int = 100_000,
    eps: float = 1e-4,
    locally_biased: bool = True,
) -> DirectResult:
    """Minimise ``func`` (a batch function, (m, d) -> (m,)) over ``[0, 1]^dim``."""
    if dim < 1 or maxfun < 1:
        raise ValueError(f"DIRECT needs dim >= 1 and maxfun >= 1, got {dim} and {maxfun}")
    cap = maxfun + 2 * dim
    centres = np.empty((cap, dim))
    levels = np.zeros((cap, dim), dtype=np.int64)
    values = np.empty(cap)
    centres[0] = 0.5
    values[0] = _finite(np.asarray(func(centres[:1]), dtype=float).reshape(-1))[0]
    n = 1
    nit = 0
    third_powers = 3.0 ** -np.arange(0, 64, dtype=float)
    size_of_total = _half_diagonal_table(dim, 63 * dim)
    sizes = np.empty(cap)
    sizes[0] = size_of_total[0]
    while n < maxfun and nit < maxiter:
        selected = np.array(_potentially_optimal(sizes[:n], values[:n], eps, locally_biased))
        parent_levels = levels[selected]
        longest = parent_levels == parent_levels.min(axis=1)[:, None]
        # Take rectangles in order while their 2 k new centres fit the remaining budget.
        keep = int(np.searchsorted(np.cumsum(2 * longest.sum(axis=1)), maxfun - n, "right"))
        if keep == 0:
            break
        selected = selected[:keep]
        nit += 1
        children = _trisect(func, centres[selected], levels[selected], third_powers, size_of_total)
        new = slice(n, n + len(children.values))
        centres[new], values[new] = children.centres, children.values
        levels[new], sizes[new] = children.levels, children.sizes
        n += len(children.values)
        levels[selected] += longest[:keep]
        sizes[selected] = size_of_total[levels[selected].sum(axis=1)]
    best = int(np.argmin(values[:n]))
    return DirectResult(
        x=centres[best].copy(),
        fun=float(values[best]),
        X=centres[:n].copy(),
        f=values[:n].copy(),
        nfev=n,
        nit=nit,
    )


@dataclass(frozen=True)
class _Children:
    """The new rectangles of one iteration: centres (m, d), values, levels (m, d), sizes."""

    centres: Array
    values: Array
    levels: NDArray[np.int64]
    sizes: Array


def _trisect(
    func: BatchFunction,
    parent_centres: Array,
    parent_levels: NDArray[np.int64],
    third_powers: Array,
    size_of_total: Array,
) -> _Children:
    """Trisect each selected rectangle along its longest axes (eqs. 21-23), all new centres
    planned as arrays and evaluated in one batch. Rows: one per (rectangle, longest axis)."""
    dim = parent_centres.shape[1]
    lmin = parent_levels.min(axis=1)
    longest = parent_levels == lmin[:, None]
    counts = longest.sum(axis=1)
    rect, axis = np.nonzero(longest)
    pairs = len(rect)
    delta = third_powers[lmin[rect] + 1]
    batch = np.repeat(parent_centres[rect], 2, axis=0)  # c + delta e_i, c - delta e_i
    batch[0::2, :][np.arange(pairs), axis] += delta
    batch[1::2, :][np.arange(pairs), axis] -= delta
    vals = _finite(np.asarray(func(batch), dtype=float).reshape(-1)).reshape(pairs, 2)
    # Within each rectangle rank its longest axes by w_i (eq. 21), stable on ties; the
    # child along the axis of rank r is trisected along every axis of rank <= r.
    order = np.lexsort((np.minimum(vals[:, 0], vals[:, 1]), rect))
    rank = np.arange(pairs) - np.repeat(np.cumsum(counts) - counts, counts)
    rank_of_axis = np.full(longest.shape, dim, dtype=np.int64)
    rank_of_axis[rect[order], axis[order]] = rank
    r = rect[order]
    child_levels = parent_levels[r] + (rank_of_axis[r] <= rank[:, None])
    child_sizes = size_of_total[parent_levels[r].sum(axis=1) + rank + 1]
    return _Children(
        centres=batch.reshape(pairs, 2, dim)[order].reshape(-1, dim),
        values=vals[order].reshape(-1),
        levels=np.repeat(child_levels, 2, axis=0),
        sizes=np.repeat(child_sizes, 2),
    )


def scipy_direct_minimize(
    func: BatchFunction,
    dim: int,
    maxfun: int,
    maxiter: int = 100_000,
    eps: float = 1e-4,
    locally_biased: bool = True,
) -> DirectResult:
    """The same problem through ``scipy.optimize.direct``, one point per call."""
    from scipy.optimize import direct

    seen_x: list[Array] = []
    seen_f: list[float] = []

    def scalar(x: Array) -> float:
        value = float(np.asarray(func(x.reshape(1, -1)))[0])
        value = value if np.isfinite(value) else 1e300
        seen_x.append(np.array(x, dtype=float))
        seen_f.append(value)
        return value

    result = direct(
        scalar,
        [(0.0, 1.0)] * dim,
        eps=eps,
        maxfun=maxfun,
        maxiter=maxiter,
        locally_biased=locally_biased,
        vol_tol=1e-300,
        len_tol=1e-12,
    )
    return DirectResult(
        x=np.asarray(result.x, dtype=float),
        fun=float(result.fun),
        X=np.array(seen_x),
        f=np.array(seen_f),
        nfev=int(result.nfev),
        nit=int(result.nit),
    )
