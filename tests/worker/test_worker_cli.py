"""``graspbo objects | evaluate | scan`` as a user runs them: subprocesses, stdout, exit codes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np


def _graspbo(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "graspbo.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def test_objects_json_lists_sizes_and_bounds() -> None:
    run = _graspbo("objects", "--json")
    assert run.returncode == 0, run.stderr
    objects = {o["name"]: o for o in json.loads(run.stdout)["objects"]}
    assert len(objects) == 8  # the paper's seven and mug_side, the handle's alternative
    mug = objects["mug"]
    assert mug["kind"] == "mug"
    names = [p["name"] for p in mug["grasp_space"]["2d"]["parameters"]]
    assert names == ["distance_m", "offset_m"]
    assert mug["size_m"][2] == 0.08


def test_evaluate_prints_one_json_object() -> None:
    run = _graspbo(
        "evaluate",
        "--object",
        "mug",
        "--set",
        "distance_m=0.02",
        "--set",
        "offset_m=0.01",
        "--json",
    )
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)  # nothing else on stdout (no PyBullet banner)
    assert "pybullet build time" not in run.stderr  # nor on stderr
    for key in ("quality", "force_closure", "contacts", "collision", "backoff_m", "seconds"):
        assert key in data
    assert isinstance(data["contacts"], int)


def test_evaluate_with_noise_is_reproducible_by_seed() -> None:
    args = (
        "evaluate",
        "--object",
        "sphere",
        "--set",
        "distance_m=0.01",
        "--noise-position-m",
        "0.002",
        "--noise-rotation-rad",
        "0.02",
        "--noise-output",
        "0.01",
        "--seed",
        "5",
        "--json",
    )
    a, b = json.loads(_graspbo(*args).stdout), json.loads(_graspbo(*args).stdout)
    assert a["quality"] == b["quality"]
    assert a["quality_noise_free"] is not None


def test_evaluate_bad_input_is_a_one_line_error() -> None:
    run = _graspbo("evaluate", "--object", "cup", "--set", "distance_m=0.01")
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        "graspbo evaluate: error: unknown object 'cup': expected one of sphere, wine_glass, "
        "cylinder, mug, cuboid, rotated_cuboid, star_prism, mug_side"
    ]
    run = _graspbo("evaluate", "--object", "mug", "--set", "distance_m=1")
    assert run.returncode == 2
    assert "outside its bounds" in run.stderr


def test_scan_writes_the_grid_and_a_heat_map(tmp_path: Path) -> None:
    out, png = tmp_path / "scan.npz", tmp_path / "scan.png"
    run = _graspbo(
        "scan",
        "--object",
        "star_prism",
        "--grid",
        "6",
        "--workers",
        "2",
        "--out",
        str(out),
        "--png",
        str(png),
    )
    assert run.returncode == 0, run.stderr
    data = np.load(out)
    assert data["quality"].shape == (6, 6)
    assert data["axis_distance_m"][0] == 0.0
    assert not data["collision"].any() and data["force_closure"].any()
    assert str(data["procedure"]) == "place" and str(data["closure"]) == "rigid"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Approach mode: the hand never starts in collision either.
    run = _graspbo(
        "scan", "--object", "star_prism", "--grid", "4", "--workers", "1", "--out", str(out),
        "--procedure", "approach", "--closure", "breakaway",
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert str(np.load(out)["procedure"]) == "approach"


def test_unknown_closure_or_procedure_is_a_one_line_error() -> None:
    for flag, value, choices in (
        ("--closure", "soft", "rigid, breakaway"),
        ("--procedure", "fly", "place, approach"),
    ):
        run = _graspbo("evaluate", "--object", "mug", "--set", "distance_m=0.01", flag, value)
        assert run.returncode == 2
        kind = flag.lstrip("-")
        assert run.stderr.strip().splitlines() == [
            f"graspbo evaluate: error: unknown {kind} {value!r}: expected one of {choices}"
        ]


def test_objects_and_evaluate_take_the_hand() -> None:
    run = _graspbo("objects", "--hand", "parallel", "--json")
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert data["hand"]["name"] == "parallel" and data["hand"]["reach_m"] == 0.0469
    cuboid = {o["name"]: o for o in data["objects"]}["cuboid"]["grasp_space"]
    distance = cuboid["2d"]["parameters"][0]
    assert (distance["name"], distance["high"]) == ("distance_m", 0.0519)
    assert "spread_rad" not in [p["name"] for p in cuboid["all"]["parameters"]]
    barrett = json.loads(_graspbo("objects", "--json").stdout)
    assert barrett["hand"]["name"] == "barrett"
    assert "spread_rad" in [
        p["name"] for p in barrett["objects"][0]["grasp_space"]["all"]["parameters"]
    ]
    run = _graspbo(
        "evaluate", "--object", "cuboid", "--set", "distance_m=0.01", "--hand", "parallel", "--json"
    )
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert data["hand"] == "parallel" and data["force_closure"]
    assert data["finger_stops"] == {"left": "object", "right": "object"}


def test_an_unknown_hand_or_a_parameter_it_lacks_is_a_one_line_error(tmp_path: Path) -> None:
    cases = [
        (
            ("evaluate", "--object", "mug", "--set", "distance_m=0.01", "--hand", "robotiq"),
            "unknown hand 'robotiq': expected one of barrett, parallel",
        ),
        (
            ("objects", "--hand", "robotiq"),
            "unknown hand 'robotiq': expected one of barrett, parallel",
        ),
        (
            ("evaluate", "--object", "mug", "--set", "spread_rad=1", "--hand", "parallel"),
            "grasp parameter 'spread_rad' does not apply to the parallel hand: expected some of "
            "distance_m, offset_m, lateral_m, azimuth_rad, elevation_rad, roll_rad",
        ),
        (
            ("scan", "--object", "mug", "--out", str(tmp_path / "s.npz"), "--hand", "parallel",
             "--closure", "breakaway"),
            "closure 'breakaway' does not apply to the parallel hand: expected rigid",
        ),
    ]  # fmt: skip
    for args, message in cases:
        run = _graspbo(*args)
        assert run.returncode == 2, run.stderr
        assert "Traceback" not in run.stderr
        assert run.stderr.strip().splitlines() == [f"graspbo {args[0]}: error: {message}"]
    assert not list(tmp_path.iterdir())


def test_scan_records_the_hand(tmp_path: Path) -> None:
    out = tmp_path / "scan.npz"
    run = _graspbo(
        "scan", "--object", "cuboid", "--grid", "5", "--workers", "1", "--out", str(out),
        "--hand", "parallel",
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    data = np.load(out)
    assert str(data["hand"]) == "parallel"
    assert data["axis_distance_m"][-1] == 0.0519
    assert data["force_closure"].any()


def test_a_closed_pipe_ends_the_command_quietly() -> None:
    """`graspbo objects --json | head -1`: the reader is gone before the output is written."""
    import os

    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        run = subprocess.run(
            [sys.executable, "-m", "graspbo.cli", "objects", "--json"],
            stdout=write_end,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
            check=False,
        )
    finally:
        os.close(write_end)
    assert run.returncode == 141
    assert run.stderr == ""
