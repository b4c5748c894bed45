"""A grasp run's report of its chosen grasp under pose noise: the real `graspbo run` (its
router, its worker processes, Zenoh on loopback), the files it writes read back."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from graspbo_common.protocol import ObjectiveSpec, PoseNoiseSpec
from graspbo_optimizer.robustness import REPORT_NOISE, fragile, report_noise
from support import GRASPBO


def _run(tmp_path: Path, *extra: str) -> tuple[subprocess.CompletedProcess[str], Path]:
    done = subprocess.run(
        [GRASPBO, "run", "--max-trials", "6", "--out", str(tmp_path), "--run-id", "r",
         "--quiet", "--no-record", *extra],
        check=False, capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    return done, tmp_path / "r"


def _stopped(run_dir: Path) -> dict[str, object]:
    records = [json.loads(line) for line in (run_dir / "trials.jsonl").read_text().splitlines()]
    return next(r for r in records if r.get("event") == "stopped")


def test_the_chosen_grasp_is_executed_under_pose_noise_and_reported(tmp_path: Path) -> None:
    done, run_dir = _run(tmp_path, "--report-executions", "8")
    assert done.returncode == 0, done.stderr
    summary = json.loads((run_dir / "summary.json").read_text())
    robust = summary["robust"]
    assert robust["executions"] == 8
    assert robust["position_sigma_m"] == REPORT_NOISE.position_sigma_m  # the run had none
    assert robust["noise_free"] == pytest.approx(summary["incumbent"]["value"])
    assert robust["p10"] <= robust["mean"] <= max(robust["noise_free"], robust["mean"])
    assert 0.0 <= robust["force_closure_share"] <= 1.0
    assert robust["fragile"] == fragile(robust)
    assert _stopped(run_dir)["robust"] == robust
    assert "under 8 executions with 2 mm" in done.stdout
    assert " mm" in done.stdout.splitlines()[1]  # parameters in millimetres
    assert ("WARNING: the reported grasp is fragile" in done.stdout) == robust["fragile"]


def test_report_executions_0_skips_the_report(tmp_path: Path) -> None:
    done, run_dir = _run(tmp_path, "--report-executions", "0")
    assert done.returncode == 0, done.stderr
    assert json.loads((run_dir / "summary.json").read_text())["robust"] is None
    assert "robust" not in _stopped(run_dir)
    assert "pose noise" not in done.stdout


@pytest.mark.parametrize("value", ["-1", "1025", "lots"])
def test_a_bad_report_executions_is_a_one_line_error(tmp_path: Path, value: str) -> None:
    done, run_dir = _run(tmp_path, "--report-executions", value)
    assert done.returncode == 2
    assert "--report-executions" in done.stderr and "0 to 1024" in done.stderr
    assert not run_dir.exists()


def test_a_grasp_is_fragile_below_half_its_quality_or_80_percent_force_closure() -> None:
    base = {"noise_free": 0.2, "mean": 0.15, "force_closure_share": 0.9}
    assert not fragile(base)
    assert fragile({**base, "mean": 0.09})
    assert fragile({**base, "force_closure_share": 0.75})
    # A grasp that is not force closure noise-free is judged by its closures alone.
    assert not fragile({"noise_free": -0.1, "mean": -0.5, "force_closure_share": 0.9})


def test_the_report_uses_the_runs_own_pose_noise_without_its_output_noise() -> None:
    noisy = ObjectiveSpec("grasp", object="mug", noise=PoseNoiseSpec(0.004, 0.05, 0.01))
    assert report_noise(noisy) == PoseNoiseSpec(0.004, 0.05, 0.0)
    assert report_noise(ObjectiveSpec("grasp", object="mug")) == REPORT_NOISE
    output_only = ObjectiveSpec("grasp", object="mug", noise=PoseNoiseSpec(0.0, 0.0, 0.01))
    assert report_noise(output_only) == REPORT_NOISE
