"""``graspbo experiment truth|random --quick --hand parallel --objects ...``: the ground truth
and BO vs random for another hand on some objects, end to end through the real command."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from support import run_graspbo, same_failures

OBJECTS = ("sphere", "cuboid")
SCOPE = ("--quick", "--hand", "parallel", "--objects", ",".join(OBJECTS))


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("parallel") / "out"
    for which in ("truth", "random"):
        done = run_graspbo("experiment", which, *SCOPE, "--out", str(out), timeout=300)
        assert done.returncode == 0, done.stderr
    return out


def test_truth_is_the_parallel_hands_on_the_objects_asked_for(quick: Path) -> None:
    truth = json.loads((quick / "truth" / "truth.json").read_text())
    assert truth["hand"] == "parallel" and tuple(truth["objects"]) == OBJECTS
    for name, t in truth["objects"].items():
        with np.load(quick / t["npz"]) as scan:
            assert str(scan["hand"]) == "parallel"
            assert scan["quality"].shape == (truth["grid"], truth["grid"])
            # The parallel hand's space: distance up to its reach (46.9 mm) + 5 mm.
            assert scan["axis_distance_m"][-1] == pytest.approx(0.0519)
            assert float(np.nanmax(scan["quality"])) == pytest.approx(t["max"])
        assert "--hand parallel" in t["scan_command"]
        assert (quick / t["png"]).stat().st_size > 10_000, name
    # Two pads on a cuboid's faces hold it: force closure over much of the map.
    assert truth["objects"]["cuboid"]["force_closure_fraction"] > 0.3


def test_bo_vs_random_runs_the_hand_on_those_objects(quick: Path) -> None:
    record = json.loads((quick / "random" / "random.json").read_text())
    assert record["hand"] == "parallel" and tuple(record["objects"]) == OBJECTS
    assert "--hand=parallel" in record["command"]
    with np.load(quick / "random" / "curves.npz") as curves:
        for method in ("bo", "random"):
            for name in OBJECTS:
                observed = curves[f"{method}/{name}/observed"]
                assert observed.shape == (record["seeds"], record["trials"])
                # NaN: a dynamic closing that did not come to rest (a failed trial), in both
                same_failures(curves, f"{method}/{name}")
        assert not any(k.split("/")[1] == "mug" for k in curves.files)
    assert set(record["figures"]) == {"all", *OBJECTS}
    for figure in record["figures"].values():
        assert (quick / figure).stat().st_size > 10_000


def test_the_folders_report_has_both_sections_and_its_links_resolve(quick: Path) -> None:
    doc = quick / "results.md"
    text = doc.read_text()
    assert text.startswith("# Results: the parallel hand on sphere, cuboid")
    assert "## Ground truth" in text and "## BO versus random search" in text
    assert "Not run yet" not in text and "| cuboid |" in text and "| mug |" not in text
    links = [part.split(")")[0] for part in text.split("](")[1:]]
    assert links and all((doc.parent / link).exists() for link in links)
    # `report` alone finds the hand and the objects in the folder's ground truth.
    done = run_graspbo("experiment", "report", "--out", str(quick), timeout=120)
    assert done.returncode == 0, done.stderr
    assert doc.read_text().startswith("# Results: the parallel hand on sphere, cuboid")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ("table1", "--hand", "parallel"),
            "experiment table1 runs the paper's hand and objects: --hand, --objects and "
            "--object-file apply to truth and random (run each of them, then `report`)",
        ),
        (
            ("truth", "--physics", "wobbly"),
            "unknown physics 'wobbly': expected one of dynamic, kinematic",
        ),
        (("truth", "--hand", "robotiq"), "unknown hand 'robotiq': expected one of barrett, "),
        (("truth", "--objects", "sphere,cup"), "unknown object 'cup': expected one of sphere"),
        (
            ("truth", "--objects", "sphere,sphere"),
            "--objects 'sphere,sphere': expected distinct object names separated by commas",
        ),
        (
            ("random", "--dims", "distance_m,offset_m"),
            "--dims applies to highdim (the experiment in grasp spaces of one's choice), not "
            "to random",
        ),
        (
            ("highdim", "--dims", "distance_m,roll"),
            "--dims distance_m,roll: unknown grasp parameter 'roll': expected some of "
            "distance_m, offset_m,",
        ),
        (
            ("highdim", "--dims", "offset_m,offset_m"),
            "--dims 'offset_m,offset_m': expected distinct parameter names separated by commas",
        ),
    ],
)
def test_a_scope_that_cannot_run_is_one_line(
    tmp_path: Path, args: tuple[str, ...], message: str
) -> None:
    done = run_graspbo("experiment", *args, "--out", str(tmp_path / "out"), timeout=60)
    assert done.returncode == 2
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith(f"graspbo experiment: error: {message}")
    assert not (tmp_path / "out").exists()


def test_random_asks_for_the_hands_ground_truth_first(tmp_path: Path) -> None:
    out = tmp_path / "out"
    barrett = run_graspbo(
        "experiment", "truth", "--quick", "--objects", "sphere", "--out", str(out), timeout=120
    )
    assert barrett.returncode == 0, barrett.stderr
    done = run_graspbo(
        "experiment", "random", "--quick", "--hand", "parallel", "--objects", "sphere",
        "--out", str(out), timeout=60,
    )  # fmt: skip
    assert done.returncode == 2
    assert "is the ground truth of the barrett hand: expected the parallel hand" in done.stderr
    assert "run `graspbo experiment truth --hand parallel --objects sphere" in done.stderr
