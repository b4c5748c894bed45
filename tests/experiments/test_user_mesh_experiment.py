"""``graspbo experiment truth|random --object-file``: the ground truth and BO vs random on a
user's mesh, through the real command."""

from __future__ import annotations

import json
from pathlib import Path

import trimesh
from support import run_graspbo


def test_truth_and_random_run_on_a_mesh_file(tmp_path: Path) -> None:
    mesh = tmp_path / "capsule.stl"
    capsule = trimesh.creation.capsule(height=0.06, radius=0.02, count=[16, 8])
    capsule.apply_scale([1.0, 0.7, 1.0])
    capsule.export(mesh)
    out = tmp_path / "out"
    for which in ("truth", "random"):
        done = run_graspbo(
            "experiment", which, "--quick", "--out", str(out), "--object-file", str(mesh)
        )
        assert done.returncode == 0, done.stderr
    truth = json.loads((out / "truth" / "truth.json").read_text())
    assert list(truth["objects"]) == ["capsule"]
    assert f"--object-file={mesh}" in truth["objects"]["capsule"]["scan_command"]
    random = json.loads((out / "random" / "random.json").read_text())
    assert random["objects"]["capsule"]["bo_vs_random"]["result"] in (
        "better",
        "worse",
        "no clear difference",
    )
    assert "capsule" in (out / "results.md").read_text()
    refused = run_graspbo(
        "experiment", "robust", "--quick", "--out", str(out), "--object-file", str(mesh)
    )
    assert refused.returncode == 2
    assert "--objects and --object-file apply to truth and random" in refused.stderr
