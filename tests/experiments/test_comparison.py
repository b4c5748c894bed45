"""Verdicts between methods and the share of trials on the faces of the box."""

from __future__ import annotations

import numpy as np

from graspbo.experiments.comparison import (
    boundary_share,
    curve_matrix,
    picked_curve_matrix,
    verdict,
)


def test_a_method_whose_incumbent_is_always_higher_is_better_by_area_and_at_the_end():
    rng = np.random.default_rng(0)
    low = np.sort(rng.uniform(-2.0, -1.0, (12, 30)), axis=1)
    high = low + 1.5
    v = verdict(high, low)
    assert v["result"] == "better" and v["final"]["result"] == "better"
    assert verdict(low, high)["result"] == "worse"


def test_identical_methods_show_no_clear_difference():
    C = np.tile(np.linspace(-1.0, 0.0, 10), (5, 1))
    assert verdict(C, C.copy())["result"] == "no clear difference"


def test_curve_matrix_is_one_incumbent_curve_per_seed():
    observed = np.array([[0.0, 1.0, 0.5], [2.0, 1.0, 3.0]])
    noise_free = np.array([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    assert curve_matrix(observed, noise_free).tolist() == [[0.1, 0.2, 0.2], [0.4, 0.4, 0.6]]


def test_boundary_share_counts_trials_with_any_coordinate_at_a_face():
    units = np.array([[[0.5, 0.5], [0.0, 0.3], [0.4, 0.999], [0.02, 0.98]]])
    assert boundary_share(units, first=4) == 0.5
    assert boundary_share(units, first=2) == 0.5
    assert boundary_share(units, first=1) == 0.0
    # The near face alone: the first coordinate (distance_m) at its lower bound.
    assert boundary_share(units, first=4, near_only=True) == 0.25


def test_picked_curve_is_the_noise_free_quality_of_the_reported_trial():
    noise_free = np.array([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    picks = np.array([[0, 0, 2], [0, 1, 1]])
    assert picked_curve_matrix(noise_free, picks).tolist() == [[0.1, 0.1, 0.3], [0.4, 0.5, 0.5]]
