"""``graspbo experiment truth|random --quick --physics dynamic``: the ground truth and BO vs
random with the hand closing on a free object, end to end through the real command, and the
kinematic ground truth refused as the measure of a dynamic experiment."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from support import run_graspbo

SCOPE = ("--quick", "--objects", "sphere")


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("dynamic") / "out"
    for which in ("truth", "random"):
        done = run_graspbo(
            "experiment", which, *SCOPE, "--physics", "dynamic", "--out", str(out), timeout=300
        )
        assert done.returncode == 0, done.stderr
    return out


def test_the_ground_truth_says_it_was_made_by_the_dynamic_closing(quick: Path) -> None:
    truth = json.loads((quick / "truth" / "truth.json").read_text())
    assert truth["physics"] == "dynamic"
    sphere = truth["objects"]["sphere"]
    assert "--physics dynamic" in sphere["scan_command"]
    assert sphere["approach"] is None
    assert 0.0 <= sphere["failed_fraction"] < 0.05
    with np.load(quick / sphere["npz"]) as scan:
        quality = scan["quality"]
    assert sphere["max"] == pytest.approx(float(np.nanmax(quality)))
    assert np.isfinite(sphere["max_neighbour_median_ratio"])


def test_bo_vs_random_ran_on_the_dynamic_closing(quick: Path) -> None:
    random = json.loads((quick / "random" / "random.json").read_text())
    assert random["physics"] == "dynamic"
    assert "--physics=dynamic" in random["command"]
    assert set(random["objects"]["sphere"]["failed_trials"]) == {"bo", "random"}
    assert (
        (quick / "results.md")
        .read_text()
        .startswith("# Results: the barrett hand on sphere, dynamic closing")
    )


def test_a_kinematic_experiment_refuses_the_dynamic_ground_truth(quick: Path) -> None:
    done = run_graspbo(
        "experiment", "random", *SCOPE, "--physics", "kinematic", "--out", str(quick),
        timeout=120,
    )  # fmt: skip
    assert done.returncode == 2
    errors = [line for line in done.stderr.splitlines() if "error" in line]
    assert len(errors) == 1 and "the ground truth of the dynamic grasper" in errors[0], errors
    assert "Traceback" not in done.stderr
