"""``graspbo show``: a run's grasp as a PNG, with no display: the real command on a real run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from support import run_graspbo


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


@pytest.fixture(scope="module")
def grasp_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    where = tmp_path_factory.mktemp("show")
    out = run_graspbo(
        "run", "--max-trials", "5", "--workers", "1", "--physics", "kinematic",
        "--report-executions", "0", "--no-record", "--quiet", "--json", cwd=where, timeout=180,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    return Path(json.loads(out.stdout)["run_dir"])


def test_a_runs_reported_grasp_is_drawn(grasp_run: Path, tmp_path: Path) -> None:
    png = tmp_path / "grasp.png"
    out = run_graspbo("show", str(grasp_run), "--png", str(png), timeout=120)
    assert out.returncode == 0, out.stderr
    summary = json.loads((grasp_run / "summary.json").read_text())
    reported = summary["incumbent"] or summary["best"]
    assert out.stdout.startswith("mug (barrett, kinematic): quality ")
    assert f"{reported['value']:.4f}" in out.stdout  # closed again: the run's own value
    width, height = _png_size(png)
    assert width > 600 and height > 300


def test_one_trial_of_a_run_and_one_grasp_of_an_object(grasp_run: Path, tmp_path: Path) -> None:
    png = tmp_path / "t.png"
    out = run_graspbo("show", str(grasp_run), "--trial", "2", "--png", str(png), timeout=120)
    assert out.returncode == 0, out.stderr
    assert png.exists()
    out = run_graspbo(
        "show", "--object", "sphere", "--physics", "kinematic", "--set", "distance_m=0.01",
        "--png", str(tmp_path / "o.png"), timeout=120,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("sphere (barrett, kinematic): quality ")


@pytest.mark.parametrize(
    ("args", "said"),
    [
        (["--trial", "99"], "has no trial 99 (it has 0 to 4)"),
        (["--trial", "-1"], "argument --trial: expected an integer from 0 to 1000000"),
    ],
)
def test_a_trial_the_run_does_not_have_is_one_line(
    grasp_run: Path, tmp_path: Path, args: list[str], said: str
) -> None:
    out = run_graspbo("show", str(grasp_run), *args, "--png", str(tmp_path / "x.png"))
    assert out.returncode == 2
    assert out.stderr.strip().splitlines()[-1].startswith("graspbo show: error: ")
    assert said in out.stderr and "Traceback" not in out.stderr


def test_a_folder_that_is_no_run_is_one_line(tmp_path: Path) -> None:
    out = run_graspbo("show", str(tmp_path), "--png", str(tmp_path / "x.png"))
    assert out.returncode == 2 and "is not a run folder" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_the_catalogue_is_drawn(tmp_path: Path) -> None:
    png = tmp_path / "objects.png"
    out = run_graspbo("show", "--catalogue", "--png", str(png), timeout=120)
    assert out.returncode == 0, out.stderr
    width, height = _png_size(png)
    assert width > 1000 and height > 500
