"""``graspbo experiment all --quick``: every experiment end to end, through the real command
(the Table I part through the distributed service), and the outputs it promises."""

from __future__ import annotations

import csv
import importlib.util
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from graspbo_common.objects import OBJECT_NAMES
from support import run_graspbo, same_failures

# The whole suite of experiments on the dynamic closing, at the quick sizes.
pytestmark = [pytest.mark.slow, pytest.mark.timeout(1200)]


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("experiments") / "tmp"
    result = run_graspbo("experiment", "all", "--quick", "--out", str(out), timeout=1200)
    assert result.returncode == 0, result.stderr
    return out


def test_truth_scans_every_object_with_its_command(quick: Path):
    truth = json.loads((quick / "truth" / "truth.json").read_text())
    assert set(truth["objects"]) == set(OBJECT_NAMES)
    for name, t in truth["objects"].items():
        with np.load(quick / t["npz"]) as scan:
            q = scan["quality"]
            assert q.shape == (truth["grid"], truth["grid"])
            assert float(np.nanmax(q)) == pytest.approx(t["max"])
            assert "graspbo experiment truth" in str(scan["command"])
        assert t["max_palm_clear"] <= t["max"]
        assert (quick / t["png"]).stat().st_size > 10_000, name


def test_scan1d_stops_and_draws_both_cases(quick: Path):
    scan1d = json.loads((quick / "scan1d" / "scan1d.json").read_text())
    assert set(scan1d["cases"]) == {"sphere", "star_prism"}
    sphere = scan1d["cases"]["sphere"]
    assert sphere["start_contacts"] == 0
    for case in scan1d["cases"].values():
        assert case["stopped_by"] in ("ei", "budget")
        assert len(case["samples_m"]) == case["trials"]
        assert (quick / case["png"]).stat().st_size > 10_000


def test_table1_has_a_run_per_object_and_seed_from_the_service(quick: Path):
    with (quick / "table1" / "runs.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert {r["object"] for r in rows} == set(OBJECT_NAMES)
    for r in rows:
        assert 1 <= int(r["trials"]) <= 12
        assert r["stopped_by"] in ("ei", "budget")
        journal = quick / "raw" / "table1" / f"table1-{r['object']}-s{r['seed']}" / "trials.jsonl"
        assert journal.exists()
    table = json.loads((quick / "table1" / "table1.json").read_text())
    assert table["objects"]["sphere"]["paper"] == {"trials": 551, "t5": 14, "t10": 14, "t20": 14}


def test_bo_vs_random_curves_and_figures(quick: Path):
    record = json.loads((quick / "random" / "random.json").read_text())
    with np.load(quick / "random" / "curves.npz") as curves:
        for method in ("bo", "random"):
            for name in OBJECT_NAMES:
                observed = curves[f"{method}/{name}/observed"]
                assert observed.shape == (record["seeds"], record["trials"])
                # NaN: a dynamic closing that did not come to rest (a failed trial), in both
                same_failures(curves, f"{method}/{name}")
                picks = curves[f"{method}/{name}/posterior_pick"]
                if method == "random":
                    assert (picks == -1).all()
                else:  # after trial k the pick is one of the first k+1 trials
                    k = np.arange(record["trials"])
                    assert ((picks >= 0) & (picks <= k)).all()
    for name in OBJECT_NAMES:
        entry = record["objects"][name]
        assert entry["bo_posterior_mean_vs_random"]["result"] in (
            "better",
            "worse",
            "no clear difference",
        )
        assert 0.0 <= entry["near_face_share"]["bo"] <= entry["boundary_share"]["bo"]
    for figure in record["figures"].values():
        assert (quick / figure).stat().st_size > 10_000


def test_peers_ran_or_say_what_is_missing(quick: Path):
    record = json.loads((quick / "peers" / "peers.json").read_text())
    for peer, status in record["status"].items():
        modules = {
            "skopt_gp": ["skopt"],
            "optuna_tpe": ["optuna"],
            "optuna_gp": ["optuna", "torch"],
        }
        installed = all(importlib.util.find_spec(m) for m in modules[peer])
        assert (status == "ran") == installed, (peer, status)
        if status == "ran":
            assert "bo_vs_peer" in record["objects"]["mug"][peer]


def test_robust_experiment_scores_every_reported_grasp(quick: Path):
    record = json.loads((quick / "robust" / "robust.json").read_text())
    n, seeds = record["trials"], record["seeds"]
    with np.load(quick / "robust" / "curves.npz") as curves:
        for setting, objects in (
            ("2d", OBJECT_NAMES),
            ("2d_exact", OBJECT_NAMES),
            ("3d", ("sphere",)),
        ):
            assert set(record["settings"][setting]["objects"]) == set(objects)
            for name in objects:
                for method in ("random", "bo", "bo_posterior_mean", "ubo"):
                    key = f"{setting}/{method}/{name}"
                    mean, p10 = curves[f"{key}/robust_mean"], curves[f"{key}/robust_p10"]
                    assert mean.shape == p10.shape == (seeds, n)
                    # NaN: no grasp reported yet (every trial so far failed), or the
                    # reported one's executions all failed: dynamic closings, rare.
                    scored = np.isfinite(mean)
                    assert scored.mean() > 0.8 and (p10[scored] <= mean[scored] + 1e-12).all()
                    # After trial k the reported grasp is one of the first k+1 trials (-1:
                    # none yet).
                    reported = curves[f"{key}/reported_trial"]
                    assert ((reported >= -1) & (reported <= np.arange(n))).all()
                    assert (reported[scored] >= 0).all()
                    d = 3 if setting == "3d" else 2
                    assert curves[f"{key}/unit"].shape == (seeds, n, d)
                # BO and its posterior-mean pick are the same runs, reported differently.
                np.testing.assert_array_equal(
                    curves[f"{setting}/bo/{name}/unit"],
                    curves[f"{setting}/bo_posterior_mean/{name}/unit"],
                )
        # Exact executions: what was observed is the noise-free quality.
        exact = curves["2d_exact/ubo/sphere/observed"]
        np.testing.assert_array_equal(exact, curves["2d_exact/ubo/sphere/noise_free"])
        assert not np.array_equal(
            curves["2d/ubo/sphere/observed"], curves["2d/ubo/sphere/noise_free"]
        )
    sphere = record["settings"]["2d"]["objects"]["sphere"]
    assert sphere["ubo_vs_bo"]["mean"]["final"]["result"] in (
        "better",
        "worse",
        "no clear difference",
    )
    with np.load(quick / "robust" / "maps" / "sphere.npz") as scan:
        grid = record["map"]["grid"]
        assert scan["robust_mean"].shape == (grid, grid)
        assert int(scan["robust_executions"]) == record["map"]["executions"]
    # The best robust cell is at least as good under noise as the noise-free best is (it
    # may beat the noise-free maximum itself: a free object settles well from poses off
    # the grid).
    assert sphere["map"]["robust_at_noise_free_max"] <= sphere["map"]["max_robust_mean"] + 1e-12
    for figure in record["figures"].values():
        assert (quick / figure).stat().st_size > 10_000


def test_highdim_searches_the_4d_and_6d_spaces(quick: Path):
    from graspbo.experiments.highdim import SPACES

    record = json.loads((quick / "highdim" / "highdim.json").read_text())
    n, seeds = record["trials"], record["seeds"]
    for name, parameters in SPACES.items():
        assert record["spaces"][name]["parameters"] == list(parameters)
        with np.load(quick / "highdim" / f"curves_{name}.npz") as curves:
            for method in ("bo", "bo_ard", "random"):
                unit = curves[f"{method}/mug/unit"]
                assert unit.shape == (seeds, n, len(parameters))
                assert ((unit >= 0) & (unit <= 1)).all()
                # NaN: a dynamic closing that did not come to rest (a failed trial), in both
                same_failures(curves, f"{method}/mug")
            # Every parameter is searched, not only the paper's two.
            assert curves["random/mug/unit"][..., 2:].std() > 0.1
        # Above three parameters the default is the paper's isotropic kernel, so the other
        # kernel is ARD, and the runs differ.
        assert record["spaces"][name]["kernel"] == "isotropic"
        assert record["spaces"][name]["other_kernel"] == "bo_ard"
        with np.load(quick / "highdim" / f"curves_{name}.npz") as curves:
            assert not np.array_equal(curves["bo/mug/unit"], curves["bo_ard/mug/unit"])
        mug = record["spaces"][name]["objects"]["mug"]
        assert mug["bo_vs_random"]["result"] in ("better", "worse", "no clear difference")
        assert mug["other_kernel_vs_bo"]["result"] in ("better", "worse", "no clear difference")
        assert (quick / record["spaces"][name]["figure"]).stat().st_size > 10_000


def test_highdim_searches_a_space_of_ones_own_with_dims(quick: Path, tmp_path: Path):
    out = tmp_path / "mine"
    shutil.copytree(quick / "truth", out / "truth")  # the 2-D map's best, as a level
    dims = "offset_m,distance_m,roll_rad"
    done = run_graspbo(
        "experiment", "highdim", "--quick", "--dims", dims, "--out", str(out), timeout=600
    )
    assert done.returncode == 0, done.stderr
    record = json.loads((out / "highdim" / "highdim.json").read_text())
    assert f"--dims={dims}" in record["command"]
    (name,) = record["spaces"]
    space = record["spaces"][name]
    assert name == "3d" and space["parameters"] == dims.split(",")
    # Up to three parameters the default is ARD, so the other kernel is the paper's.
    assert space["kernel"] == "ard" and space["other_kernel"] == "bo_isotropic"
    with np.load(out / "highdim" / "curves_3d.npz") as curves:
        for method in ("bo", "bo_isotropic", "random"):
            unit = curves[f"{method}/mug/unit"]
            assert unit.shape == (record["seeds"], record["trials"], 3)
        assert curves["random/mug/unit"][..., 2].std() > 0.1  # the roll is searched too
    text = (out / "results.md").read_text()
    assert "**3D** (`offset_m`, `distance_m`, `roll_rad`)" in text
    assert "BO (ARD, the default)" in text and "BO, isotropic" in text


def test_report_is_generated_with_links_that_resolve(quick: Path):
    doc = quick / "results.md"
    text = doc.read_text()
    assert "## 3. Table I" in text and "| sphere |" in text
    assert "## 6. Grasps under pose noise" in text
    assert "Not run yet" not in text
    links = [part.split(")")[0] for part in text.split("](")[1:]]
    assert links
    for link in links:
        assert (doc.parent / link).exists(), link
    timing = json.loads((quick / "timing.json").read_text())
    assert timing["all"]["quick"] is True


def test_holding_labels_every_grasp_of_every_object(quick: Path) -> None:
    from graspbo_common.objects import OBJECT_NAMES

    record = json.loads((quick / "holding" / "holding.json").read_text())
    assert record["grid"] == 5 and set(record["objects"]) == set(OBJECT_NAMES)
    for name, figures in record["objects"].items():
        maps = np.load(quick / "holding" / f"{name}.npz")
        assert maps["held"].shape == maps["kinematic"].shape == maps["dynamic"].shape == (5, 5)
        assert figures["grasps"] == 25
        assert figures["failed"] == int(np.isnan(maps["held"]).sum())
        for value in figures["auc"].values():
            assert value is None or 0.0 <= value <= 1.0
