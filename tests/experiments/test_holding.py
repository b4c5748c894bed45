"""``graspbo experiment holding``'s statistics against hand-computed cases (its quick run end
to end is in test_quick.py, with the other experiments')."""

from __future__ import annotations

import numpy as np
import pytest

from graspbo.experiments.holding import auc, peak_width


def test_auc_is_the_share_of_held_dropped_pairs_the_score_orders_right() -> None:
    held = np.array([1.0, 1.0, 0.0, 0.0, np.nan])
    assert auc(np.array([0.9, 0.8, 0.1, 0.2, 5.0]), held) == 1.0
    assert auc(np.array([0.1, 0.2, 0.9, 0.8, 5.0]), held) == 0.0
    # One of the four pairs wrong: 0.75; a tie counts half.
    assert auc(np.array([0.9, 0.15, 0.1, 0.2, 0.0]), held) == pytest.approx(0.75)
    assert auc(np.array([0.5, 0.5, 0.5, 0.5, 0.0]), held) == pytest.approx(0.5)
    assert auc(np.array([0.1, 0.2]), np.array([1.0, 1.0])) is None


def test_peak_width_tells_a_plateau_from_a_spike() -> None:
    plateau = np.full((5, 5), 0.2)
    plateau[2, 2] = 0.201
    spike = np.full((5, 5), 0.05)
    spike[2, 2] = 0.2
    wide, narrow = peak_width(plateau), peak_width(spike)
    assert wide["within_5_fraction"] == 1.0 and wide["neighbour_median_share"] > 0.99
    assert narrow["within_5_fraction"] == pytest.approx(1 / 25)
    assert narrow["neighbour_median_share"] == pytest.approx(0.25)
    assert narrow["max"] == 0.2
