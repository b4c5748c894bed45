"""The robust experiment's pure pieces: what a map says, UBO's input noise, the wins."""

from __future__ import annotations

import numpy as np
import pytest

from graspbo.experiments.report_robust import robust_summary
from graspbo.experiments.robust import input_noise, map_summary


def test_map_summary_finds_both_maxima_and_the_robust_value_at_the_noise_free_one():
    quality = np.array([[0.3, -1.0], [0.1, 0.2]])
    mean = np.array([[-0.5, -1.0], [0.08, 0.15]])
    data = {
        "axis_distance_m": np.array([0.0, 0.05]),
        "axis_offset_m": np.array([-0.01, 0.01]),
        "quality": quality,
        "robust_mean": mean,
        "robust_p10": mean - 0.1,
    }
    s = map_summary(data)
    assert s["max_noise_free"] == 0.3
    assert s["argmax_noise_free"] == {"distance_m": 0.0, "offset_m": -0.01}
    assert s["robust_at_noise_free_max"] == -0.5
    assert s["max_robust_mean"] == 0.15
    assert s["argmax_robust_mean"] == {"distance_m": 0.05, "offset_m": 0.01}
    assert s["noise_free_at_robust_max"] == 0.2
    assert s["max_robust_p10"] == pytest.approx(0.05)


def test_ubo_input_noise_is_the_pose_noise_of_each_parameter():
    assert input_noise(("distance_m", "offset_m")) == (0.002, 0.002)
    assert input_noise(("distance_m", "offset_m", "roll_rad")) == (0.002, 0.002, 0.02)


def _entry(ubo: float, bo: float, result: str) -> dict:
    verdict = {"final": {"result": result, "p": 0.01}}
    return {
        "ubo": {"median_robust_mean": ubo, "median_robust_p10": ubo},
        "bo": {"median_robust_mean": bo, "median_robust_p10": bo},
        "random": {"median_robust_mean": 0.0, "median_robust_p10": 0.0},
        "ubo_vs_bo": {"mean": verdict, "p10": verdict},
        "ubo_vs_random": {"mean": verdict, "p10": verdict},
        "ubo_vs_bo_posterior_mean": {"mean": {"final": {"result": "no clear difference"}}},
    }


def test_summary_counts_higher_medians_and_significant_wins_apart():
    robust = {
        "trials": 60,
        "seeds": 20,
        "executions": 64,
        "settings": {
            "2d": {
                "title": "2-D, the paper's noise",
                "objects": {
                    "a": _entry(0.2, 0.1, "better"),
                    "b": _entry(0.2, 0.1, "no clear difference"),
                    "c": _entry(0.05, 0.1, "no clear difference"),
                },
            }
        },
    }
    (line,) = robust_summary(robust)
    assert "above BO on 2 of 3 objects (1 significantly)" in line
    assert "above random on 3 of 3 objects" in line
    assert "posterior mean: better on 0, worse on 0, no clear difference on 3" in line
