"""``graspbo experiment holding``: its statistics against hand-computed cases, and a quick run
end to end (real PyBullet, both physics, the lift-and-shake test)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from graspbo_common.objects import OBJECT_NAMES
from support import GRASPBO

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


def test_a_quick_holding_experiment_labels_every_object(tmp_path: Path) -> None:
    done = subprocess.run(
        [GRASPBO, "experiment", "holding", "--quick", "--out", str(tmp_path)],
        check=False, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    record = json.loads((tmp_path / "holding" / "holding.json").read_text())
    assert record["grid"] == 5 and set(record["objects"]) == set(OBJECT_NAMES)
    for name, figures in record["objects"].items():
        maps = np.load(tmp_path / "holding" / f"{name}.npz")
        assert maps["held"].shape == maps["kinematic"].shape == (5, 5)
        assert figures["grasps"] == 25
        assert figures["failed"] == int(np.isnan(maps["held"]).sum())
        for value in figures["auc"].values():
            assert value is None or 0.0 <= value <= 1.0
