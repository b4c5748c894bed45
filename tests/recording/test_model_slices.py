"""The model maps of a run with more than two parameters: a 2-D slice of the unit cube
through the incumbent, the d-dimensional GP itself read along that plane (pure NumPy, no
recording)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from graspbo_common.errors import GraspboError
from graspbo_common.space import Parameter, ParameterSpace
from graspbo_optimizer.expected_improvement import expected_improvement
from graspbo_optimizer.gaussian_process import GaussianProcess, Hyperparameters
from graspbo_optimizer.model_maps import (
    GRID_2D,
    ModelSnapshot,
    Slice,
    slice_grid,
    snapshot_map,
    unit_grid,
)
from graspbo_optimizer.optimizer import BOConfig, Optimizer
from graspbo_optimizer.recording import incumbent_slice, slice_axes

SPACE_4D = ParameterSpace.of(
    [
        Parameter("distance_m", 0.0, 0.1, "m"),
        Parameter("offset_m", -0.05, 0.05, "m"),
        Parameter("roll_rad", -1.5, 1.5, "rad"),
        Parameter("spread_rad", 0.0, 3.0, "rad"),
    ]
)


def _synthetic_snapshot(axes: tuple[int, int], d: int = 4) -> tuple[ModelSnapshot, int]:
    """A GP on 14 points of a smooth d-D function, with ARD hyperparameters chosen by hand
    (no fit), sliced through its best observation; and that observation's row."""
    rng = np.random.default_rng(7)
    X = rng.uniform(size=(14, d))
    y = np.sin(3 * X[:, 0]) + X[:, 1] ** 2 - 0.5 * X[:, 2] * X[:, -1] + 10.0
    best = int(np.argmax(y))
    hp = Hyperparameters(
        lengthscales=np.linspace(0.3, 0.8, d), signal_variance=1.7, noise_variance=1e-4
    )
    snap = ModelSnapshot(
        trial=14,
        X=X,
        y=y,
        P=np.zeros((0, d)),
        y_mean=float(y.mean()),
        y_sd=float(y.std()),
        hyperparameters=hp,
        xi=0.01,
        chosen=None,
        slice_at=Slice(axes, X[best], incumbent=best),
    )
    return snap, best


@pytest.mark.parametrize("axes", [(0, 1), (3, 1), (2, 0)])
def test_slice_maps_are_the_gps_mean_sd_and_ei_at_the_slices_points(
    axes: tuple[int, int],
) -> None:
    snap, best = _synthetic_snapshot(axes)
    grid, maps = snapshot_map(snap, "per_point", 0.01)
    assert grid.shape == (GRID_2D**2, 4)
    # The GP itself, point by point, at points built by hand: the incumbent with the pair's
    # coordinates replaced by the grid's ticks (x fastest, as a 2-D run's maps).
    F = (snap.y - snap.y_mean) / snap.y_sd
    gp = GaussianProcess.fit(snap.X, F, snap.hyperparameters)
    ticks = np.linspace(0.0, 1.0, GRID_2D)
    i, j = axes
    for row, (b, a) in enumerate(np.ndindex(GRID_2D, GRID_2D)):
        x = snap.X[best].copy()
        x[i], x[j] = ticks[a], ticks[b]
        mu, var = gp.posterior(x[None, :])
        ei = expected_improvement(mu, var, float(F.max()), 0.01)
        assert maps.mean[row] == pytest.approx(snap.y_mean + snap.y_sd * mu[0], abs=1e-9)
        assert maps.sd[row] == pytest.approx(snap.y_sd * np.sqrt(var[0]), abs=1e-9)
        assert maps.ei[row] == pytest.approx(snap.y_sd * ei[0], abs=1e-9)


def test_a_slice_holds_every_other_parameter_at_the_point_it_passes_through() -> None:
    through = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    grid = slice_grid(Slice((4, 1), through), 5)
    plane = unit_grid(2, 5)
    np.testing.assert_array_equal(grid[:, 4], plane[:, 0])
    np.testing.assert_array_equal(grid[:, 1], plane[:, 1])
    for k in (0, 2, 3, 5):
        assert np.all(grid[:, k] == through[k])


def test_the_incumbents_own_cell_of_a_slice_is_the_mean_at_the_incumbent() -> None:
    # A slice through a grid node: one cell is the incumbent itself.
    snap, best = _synthetic_snapshot((0, 2))
    ticks = np.linspace(0.0, 1.0, GRID_2D)
    X = snap.X.copy()
    X[best, 0], X[best, 2] = ticks[4], ticks[20]
    snap = replace(snap, X=X, slice_at=Slice((0, 2), X[best], best))
    _, maps = snapshot_map(snap, "per_point", 0.01)
    gp = GaussianProcess.fit(X, (snap.y - snap.y_mean) / snap.y_sd, snap.hyperparameters)
    mu, _ = gp.posterior(X[best][None, :])
    assert maps.mean[20 * GRID_2D + 4] == pytest.approx(snap.y_mean + snap.y_sd * mu[0], abs=1e-9)


def test_a_model_of_more_than_two_parameters_needs_a_slice() -> None:
    snap, _ = _synthetic_snapshot((0, 1))
    with pytest.raises(ValueError, match="slice"):
        snapshot_map(replace(snap, slice_at=None), "per_point", 0.01)
    with pytest.raises(ValueError, match="two different axes"):
        Slice((1, 1), np.zeros(4))


def test_a_slice_passes_through_the_box_centre_then_the_reported_grasp() -> None:
    for rule in ("observed", "posterior_mean"):
        opt = Optimizer(SPACE_4D, "bo", 3, BOConfig(stop_ei=0.0, incumbent=rule))
        cut = incumbent_slice(opt, (0, 1))
        assert cut.incumbent is None and np.all(cut.through == 0.5)
        for _ in range(7):
            trial = opt.ask()
            u = trial.unit
            opt.tell(trial.trial, float(np.sin(4 * u[0]) + u[1] - (u[2] - 0.3) ** 2 + u[3]))
        cut = incumbent_slice(opt, (2, 3))
        chosen = opt.incumbent()
        assert chosen is not None
        assert cut.incumbent == chosen.trial == opt.reported()["trial"]  # type: ignore[index]
        np.testing.assert_array_equal(cut.through, chosen.unit)
        assert cut.axes == (2, 3)


def test_the_slice_pair_defaults_to_the_first_two_and_is_checked() -> None:
    assert slice_axes(SPACE_4D) == (0, 1)
    assert slice_axes(SPACE_4D, "spread_rad,offset_m") == (3, 1)
    two = ParameterSpace.of(list(SPACE_4D.parameters[:2]))
    assert slice_axes(two) is None
    for names, why in (
        ("roll,offset_m", "unknown parameter 'roll': expected two of distance_m, offset_m"),
        ("roll_rad,roll_rad", "roll_rad twice"),
        ("roll_rad", "expected two parameter names"),
        ("roll_rad,offset_m,distance_m", "expected two parameter names"),
    ):
        with pytest.raises(GraspboError, match=why):
            slice_axes(SPACE_4D, names)
    with pytest.raises(GraspboError, match="this run has 2 parameters"):
        slice_axes(two, "distance_m,offset_m")
