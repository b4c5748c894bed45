"""The measures of docs/results.md: incumbent, threshold, trials to p %, censored quantiles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from graspbo.experiments.incumbent import (
    censored_quantile,
    incumbent_quality,
    summarise_counts,
    threshold,
    trials_to_within,
)


def test_incumbent_follows_the_best_observed_value_not_the_best_noise_free_one():
    observed = [0.1, 0.5, 0.3, 0.5, 0.9]
    noise_free = [0.2, 0.1, 0.8, 0.7, 0.4]
    # Trial 2 (observed 0.3) is truly the best, but the optimiser reports trial 1 until
    # trial 4 observes more; the tie at 0.5 keeps the earlier trial.
    assert incumbent_quality(observed, noise_free).tolist() == [0.2, 0.1, 0.1, 0.1, 0.4]


def test_a_failed_trial_is_never_the_incumbent_and_nothing_is_reported_before_one_succeeds():
    nan = math.nan
    observed = [nan, 0.2, nan, 0.1, 0.6]
    noise_free = [nan, 0.3, nan, 0.9, 0.5]
    assert incumbent_quality(observed, noise_free, before=-2.0).tolist() == [
        -2.0, 0.3, 0.3, 0.3, 0.5,
    ]  # fmt: skip
    assert math.isnan(incumbent_quality(observed, noise_free)[0])


def test_a_posterior_pick_of_no_trial_takes_the_stand_in():
    from graspbo.experiments.comparison import picked_curve_matrix

    noise_free = np.array([[math.nan, 0.3, 0.1]])
    picks = np.array([[-1, 1, 1]])
    assert picked_curve_matrix(noise_free, picks, before=-2.0).tolist() == [[-2.0, 0.3, 0.3]]


def test_incumbent_rejects_mismatched_lengths():
    with pytest.raises(ValueError, match="equal 1-D shapes"):
        incumbent_quality([1.0, 2.0], [1.0])


def test_threshold_is_a_ratio_of_a_positive_maximum():
    assert threshold(0.2, -3.0, 5) == pytest.approx(0.19)


def test_threshold_of_a_non_positive_maximum_is_measured_against_the_range():
    # max -0.1, min -2.1: 10 % of the range below the maximum.
    assert threshold(-0.1, -2.1, 10) == pytest.approx(-0.3)
    assert threshold(-0.1, -2.1, 10) < -0.1


def test_trials_to_within_counts_from_one_and_is_none_when_never_reached():
    curve = np.array([-1.0, 0.1, 0.19, 0.3])
    assert trials_to_within(curve, 0.19) == 3
    assert trials_to_within(curve, 0.31) is None


def test_censored_runs_rank_above_every_count():
    counts = [3, None, 5, None, 7]
    assert censored_quantile(counts, 0.0) == 3
    assert censored_quantile(counts, 0.5) == 7
    assert math.isinf(censored_quantile(counts, 0.75))


def test_quantile_interpolates_between_finite_counts():
    assert censored_quantile([10, 20, 30, 40], 0.5) == pytest.approx(25)
    assert censored_quantile([10, 20, 30, 40], 0.25) == pytest.approx(17.5)


def test_summary_counts_runs_that_got_there():
    summary = summarise_counts([4, None, 6])
    assert summary["reached"] == 2
    assert summary["runs"] == 3
    assert summary["median"] == 6
