"""The GP model on a grid, in quality units: what Figs 5-9 of the paper draw (pure NumPy).

Notation (shapes)::

    X: (n, d)   complete trials, unit cube        y: (n,)  their qualities
    P: (p, d)   trials in flight (pending)        G: (m, d) grid points, unit cube
    y_bar, s    the optimiser's standardisation:  F = (y - y_bar) / s

On the standardised scale the optimiser's GP gives mu(G) and sigma^2(G) (eqs. 10-11) and
EI_xi(G) (eqs. 17-18) against f_max = max F, after conditioning on its own mean at every
pending point (the Kriging believer: EI is what DIRECT maximised for the next trial).
Back in quality units::

    mean = y_bar + s mu,     sd = s sigma,     EI = s EI_xi.

A UBO run (``sigma`` given: its sigma points, :mod:`graspbo_optimizer.unscented`) also
gets the unscented mean (the weighted GP mean over each point's sigma points, what it
reports its best by) and the unscented EI that its DIRECT maximised, ``y_sd`` times the
criterion on the standardised scale.

With more than two parameters the maps are drawn on a 2-D slice of the unit cube
(:class:`Slice`): two parameters ``axes = (i, j)`` span the grid, every other one is held
at the value of a point ``through`` (the recorder passes the run's incumbent)::

    G[k] = through,  except  G[k, i] = t_a,  G[k, j] = t_b      (t on GRID_2D ticks)

so that the map is the d-dimensional model itself, read along that plane; nothing is
marginalised or re-fitted.

The maps are drawn with the optimiser's current hyperparameters and never refit them, so
drawing them does not change the run.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from graspbo_optimizer.expected_improvement import (
    XiMode,
    expected_improvement,
    exploration_margin,
)
from graspbo_optimizer.gaussian_process import GaussianProcess, Hyperparameters
from graspbo_optimizer.unscented import SigmaPoints, unscented_expected_improvement, unscented_mean

__all__ = [
    "GRID_1D",
    "GRID_2D",
    "ModelMap",
    "ModelSnapshot",
    "Slice",
    "model_map",
    "slice_grid",
    "snapshot_map",
    "unit_grid",
]

Array = NDArray[np.float64]
GRID_1D = 201
# 31 x 31 keeps a heat map at a few milliseconds (two posteriors on 961 points).
GRID_2D = 31


@dataclass(frozen=True)
class Slice:
    """A 2-D slice of the unit cube for a run with d > 2 parameters: parameters ``axes``
    (i, j; i along x) span it, every other parameter is held at ``through``'s value.

    ``through`` (d,) is a unit-cube point on the slice (its own i and j coordinates do not
    matter); ``incumbent`` is the trial it is, None when no trial is complete (the box
    centre)."""

    axes: tuple[int, int]
    through: Array
    incumbent: int | None = None

    def __post_init__(self) -> None:
        i, j = self.axes
        d = len(self.through)
        if i == j or not (0 <= i < d and 0 <= j < d):
            raise ValueError(f"a slice needs two different axes of 0..{d - 1}, got {self.axes}")


@dataclass(frozen=True)
class ModelSnapshot:
    """The GP's data when a trial was proposed (``chosen``) or the run stopped (None).

    ``X`` (n, d) and ``y`` (n,) are the complete trials, ``P`` (p, d) the other trials in
    flight, ``y_mean`` and ``y_sd`` the optimiser's standardisation, ``xi`` the proposal's
    EI margin (None: recompute it as the optimiser would).
    """

    trial: int
    X: Array
    y: Array
    P: Array
    y_mean: float
    y_sd: float
    hyperparameters: Hyperparameters
    xi: float | None
    chosen: Array | None
    sigma: SigmaPoints | None = None  # a UBO run's sigma points (unit cube)
    alpha: float = 0.0  # and its spread penalty
    trials: tuple[int, ...] = ()  # the trial number of each row of X
    degenerate: str | None = None  # why the fit is degenerate (a bound, all noise), or None
    slice_at: Slice | None = None  # d > 2: the slice the maps are drawn on


@dataclass(frozen=True)
class ModelMap:
    """Mean, standard deviation and EI on the grid points (quality units), shapes (m,);
    a UBO run's unscented mean and unscented EI too."""

    mean: Array
    sd: Array
    ei: Array
    unscented_mean: Array | None = None
    unscented_ei: Array | None = None


def unit_grid(d: int, per_axis: int) -> Array:
    """(per_axis^d, d) grid on the unit cube; for d = 2 axis 0 varies fastest (row-major
    images with x along columns)."""
    ticks = np.linspace(0.0, 1.0, per_axis)
    if d == 1:
        return ticks[:, None]
    if d == 2:
        u0, u1 = np.meshgrid(ticks, ticks)
        return np.column_stack([u0.ravel(), u1.ravel()])
    raise ValueError(f"model maps are drawn for 1 or 2 parameters, got {d}: use slice_grid")


def slice_grid(cut: Slice, per_axis: int) -> Array:
    """(per_axis^2, d) grid on ``cut``: ``cut.through`` with its coordinates ``cut.axes``
    replaced by those of :func:`unit_grid` ``(2, per_axis)`` (the first axis fastest)."""
    plane = unit_grid(2, per_axis)
    grid = np.tile(np.asarray(cut.through, dtype=float), (len(plane), 1))
    grid[:, cut.axes[0]] = plane[:, 0]
    grid[:, cut.axes[1]] = plane[:, 1]
    return grid


def model_map(
    X: Array,
    y: Array,
    y_mean: float,
    y_sd: float,
    hyperparameters: Hyperparameters,
    xi: float,
    grid: Array,
    pending: Array | None = None,
    sigma: SigmaPoints | None = None,
    alpha: float = 0.0,
) -> ModelMap:
    """The posterior and EI of the GP on ``(X, (y - y_mean) / y_sd)`` at ``grid``; with
    ``sigma``, the unscented mean and EI as well."""
    F = (np.asarray(y, dtype=float) - y_mean) / y_sd
    gp = GaussianProcess.fit(np.asarray(X, dtype=float), F, hyperparameters)
    f_max = float(F.max())
    mean, var = gp.posterior(grid)
    believer = gp
    for x in np.zeros((0, grid.shape[1])) if pending is None else pending:
        m, _ = believer.posterior(x.reshape(1, -1))
        believer = believer.with_observation(x, float(m[0]))
    if believer is not gp:
        _, believer_var = believer.posterior(grid)
    else:
        believer_var = var
    # The believer keeps the mean (it observes its own mean) and only shrinks the variance.
    ei = expected_improvement(mean, believer_var, f_max, xi)
    maps = ModelMap(mean=y_mean + y_sd * mean, sd=y_sd * np.sqrt(var), ei=y_sd * ei)
    if sigma is None:
        return maps
    u_mean = unscented_mean(gp.posterior, grid, sigma)
    u_ei = unscented_expected_improvement(believer.posterior, grid, f_max, xi, sigma, alpha)
    return replace(maps, unscented_mean=y_mean + y_sd * u_mean, unscented_ei=y_sd * u_ei)


def snapshot_map(snap: ModelSnapshot, xi_mode: XiMode, xi_fixed: float) -> tuple[Array, ModelMap]:
    """The grid (``GRID_1D`` or ``GRID_2D`` per axis; for d > 2, ``GRID_2D`` per axis on
    ``snap.slice_at``) and the maps of ``snap``; a snapshot without a margin gets the
    optimiser's own, eq. (19) as configured."""
    d = snap.X.shape[1]
    xi = snap.xi
    if xi is None:
        gp = GaussianProcess.fit(snap.X, (snap.y - snap.y_mean) / snap.y_sd, snap.hyperparameters)
        xi = exploration_margin(xi_mode, gp.quadratic_form(), gp.n, xi_fixed)
    if d <= 2:
        grid = unit_grid(d, GRID_1D if d == 1 else GRID_2D)
    elif snap.slice_at is None:
        raise ValueError(f"a model of {d} parameters is drawn on a slice: snap.slice_at is None")
    else:
        grid = slice_grid(snap.slice_at, GRID_2D)
    maps = model_map(
        snap.X,
        snap.y,
        snap.y_mean,
        snap.y_sd,
        snap.hyperparameters,
        xi,
        grid,
        snap.P,
        snap.sigma,
        snap.alpha,
    )
    return grid, maps
