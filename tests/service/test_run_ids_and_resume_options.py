"""Run ids checked before anything exists, and what a ``--resume`` command line may say:
the real ``graspbo`` command on real runs."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from launching import SLOW_OBJECTIVE, assert_each_trial_completed_once
from support import run_graspbo

from graspbo.launch import default_run_id

FAST = ("--workers", "1", "--stop-ei", "0", "--no-record", "--quiet", "--json")


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run of slow:quality stopped by its budget of 3 trials."""
    cwd = tmp_path_factory.mktemp("finished")
    (cwd / "slow.py").write_text(SLOW_OBJECTIVE)
    out = run_graspbo(
        "run", "--objective", "slow:quality", "--seed", "2", *FAST, "--max-trials", "3", cwd=cwd,
        check=True,
    )  # fmt: skip
    return Path(json.loads(out.stdout)["run_dir"])


def _files(run_dir: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(run_dir.iterdir()) if p.is_file()}


@pytest.mark.parametrize(
    "run_id", ["../escape", "a/b", "a b", ".", "..", "", "x" * 65, "tab\there", "é"]
)
def test_a_bad_run_id_is_refused_before_anything_is_created(tmp_path: Path, run_id: str) -> None:
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    out = run_graspbo("run", "--objective", "branin", "--run-id", run_id, "--out", "o", cwd=cwd)
    assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
    assert out.stderr.startswith("graspbo run: error: --run-id ")
    assert [p.name for p in tmp_path.rglob("*")] == ["cwd"]  # not even --out, nor ../escape


def test_default_run_ids_fit_64_characters_and_keep_the_functions_name() -> None:
    label = "a-very-long-package-name-with-a-long-module-name-quality-of-the-grasp"
    run_id = default_run_id(label, 123456789)
    assert len(run_id) == 64 and "-of-the-grasp-s123456789-" in run_id
    assert len(default_run_id("mug", 0)) < 64 and "-mug-s0-" in default_run_id("mug", 0)


def test_a_long_objective_name_runs_under_a_default_id(tmp_path: Path) -> None:
    package = tmp_path / "a_very_long_package_name_for_objectives"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "with_a_long_module_name.py").write_text(SLOW_OBJECTIVE)
    objective = "a_very_long_package_name_for_objectives.with_a_long_module_name:quality"
    out = run_graspbo("run", "--objective", objective, *FAST, "--max-trials", "1", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    run_id = json.loads(out.stdout)["run_id"]
    assert len(run_id) <= 64 and "_long_module_name-quality-s0-" in run_id


@pytest.mark.parametrize(
    ("options", "named"),
    [
        (["--seed", "3"], "--seed 3 (the run's: 2)"),
        (["--seed", "0"], "--seed 0 (the run's: 2)"),  # the default, given: still a conflict
        (["--objective", "branin"], "--objective branin (the run's: slow:quality)"),
        (["--object", "cup"], "--object cup (the run's: None)"),
        (["--strategy", "random"], "--strategy random (the run's: bo)"),
        (["--hand", "parallel"], "--hand parallel (the run's: barrett)"),
        (["--dims", "1"], "--dims 1 (the run's objective slow:quality has no --dims)"),
        (["--n-initial", "2"], "optimiser setting n_initial=2 (the run's: 5)"),
    ],
)
def test_resume_refuses_settings_that_conflict_with_the_run_naming_them(
    finished_run: Path, options: list[str], named: str
) -> None:
    before = _files(finished_run)
    out = run_graspbo("run", "--resume", str(finished_run), *options, "--max-trials", "9")
    assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
    assert "conflicts with the run's settings: " in out.stderr and named in out.stderr
    assert _files(finished_run) == before


@pytest.mark.parametrize("budget", ["-5", "0"])
def test_resume_validates_max_trials_as_a_new_run_does(finished_run: Path, budget: str) -> None:
    before = _files(finished_run)
    out = run_graspbo("run", "--resume", str(finished_run), "--max-trials", budget)
    assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
    assert f"argument --max-trials: expected an integer from 1 to 1000000, got {budget!r}" in (
        out.stderr
    )
    assert _files(finished_run) == before


@pytest.mark.parametrize("budget", [[], ["--max-trials", "3"]])
def test_a_finished_run_says_so_and_changes_nothing(finished_run: Path, budget: list[str]) -> None:
    before = _files(finished_run)
    out = run_graspbo("run", "--resume", str(finished_run), *FAST, *budget)
    assert out.returncode == 0, out.stderr
    assert "is finished (stopped by budget after 3 trials); nothing was changed" in out.stderr
    assert _files(finished_run) == before


def test_more_trials_continue_a_finished_run_with_the_new_timeout(tmp_path: Path) -> None:
    (tmp_path / "slow.py").write_text(SLOW_OBJECTIVE)
    out = run_graspbo(
        "run", "--objective", "slow:quality", *FAST, "--max-trials", "2", cwd=tmp_path, check=True
    )
    run_dir = Path(json.loads(out.stdout)["run_dir"])
    out = run_graspbo(
        "run", "--resume", str(run_dir), "--objective", "slow:quality", "--seed", "0", *FAST,
        "--max-trials", "4", "--trial-timeout", "30", cwd=tmp_path,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    records = [json.loads(x) for x in (run_dir / "trials.jsonl").read_text().splitlines()]
    assert_each_trial_completed_once(records, 4)
    (resumed,) = [r for r in records if r["event"] == "resumed"]
    assert resumed["max_trials"] == 4 and resumed["trial_timeout_s"] == 30.0


@pytest.mark.parametrize("budget", ["2", "1"])
def test_a_budget_below_the_trials_done_is_refused_naming_it(
    finished_run: Path, budget: str
) -> None:
    # S9: accepted as "finished", and the progress line of an interrupted run read "12/5".
    before = _files(finished_run)
    out = run_graspbo("run", "--resume", str(finished_run), *FAST, "--max-trials", budget)
    assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
    assert out.stderr.startswith(
        "graspbo run: error: argument --max-trials: the run has 3 trials already: expected N >= 3"
    )
    assert _files(finished_run) == before


@pytest.mark.parametrize(
    ("damage", "problem"),
    [
        (lambda p: p.unlink(), "was missing"),
        (lambda p: p.write_bytes(p.read_bytes()[:40]), "was torn (not JSON)"),
    ],
    ids=["missing", "torn"],
)
def test_resume_rewrites_the_summary_of_a_finished_run_from_its_journal(
    tmp_path: Path, damage: Any, problem: str
) -> None:
    # D1: a SIGKILL between the journal's stopped record and summary.json lost the summary
    # for good: the resume said "finished ... nothing was changed".
    (tmp_path / "slow.py").write_text(SLOW_OBJECTIVE)
    out = run_graspbo(
        "run", "--objective", "slow:quality", *FAST, "--max-trials", "3", cwd=tmp_path, check=True
    )
    written = json.loads(out.stdout)
    run_dir = Path(written.pop("run_dir"))
    journal = (run_dir / "trials.jsonl").read_bytes()
    damage(run_dir / "summary.json")
    out = run_graspbo("run", "--resume", str(run_dir), cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stderr.splitlines() == [
        f"graspbo run: {run_dir / 'summary.json'} {problem}: rewritten from the journal; run "
        f"{written['run_id']} is finished (stopped by budget after 3 trials); nothing else was "
        "changed: ask for more with --max-trials N (N > 3)"
    ]
    rewritten = json.loads((run_dir / "summary.json").read_text())
    assert rewritten.pop("rewritten_from_journal") is True
    for key in ("run_id", "objective", "stopped_by", "best", "incumbent", "counts", "robust"):
        assert rewritten[key] == written[key], key
    assert rewritten["workers_seen"] == written["workers_seen"]
    assert abs(rewritten["seconds"] - written["seconds"]) < 1.0
    assert (run_dir / "trials.jsonl").read_bytes() == journal  # the journal is untouched
    again = run_graspbo("run", "--resume", str(run_dir), cwd=tmp_path)
    assert "is finished" in again.stderr and "rewritten" not in again.stderr
