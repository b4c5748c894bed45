"""Torn journals and the ``graspbo journal`` command with the real ``graspbo`` processes."""

from __future__ import annotations

import json
from pathlib import Path

from launching import assert_each_trial_completed_once
from support import run_graspbo

RUN = (
    "--objective",
    "slow:quality",
    "--workers",
    "1",
    "--stop-ei",
    "0",
    "--no-record",
    "--quiet",
    "--json",
)


def tear_last_completed(journal: Path) -> int:
    """Drop the stop record and cut the last completed record in half, as a kill mid-write
    would leave it; the torn trial's number."""
    lines = journal.read_bytes().splitlines(keepends=True)
    last = max(i for i, line in enumerate(lines) if b'"event":"completed"' in line)
    journal.write_bytes(b"".join(lines[:last]) + lines[last][: len(lines[last]) // 2])
    return int(json.loads(lines[last])["trial"])


def records(journal: Path) -> list[dict]:
    return [json.loads(line) for line in journal.read_text().splitlines()]


def test_resume_resume_resume_of_a_torn_journal_keeps_every_trial(slow_objective: Path) -> None:
    out = run_graspbo("run", *RUN, "--max-trials", "4", cwd=slow_objective, check=True)
    run_dir = Path(json.loads(out.stdout)["run_dir"])
    journal = run_dir / "trials.jsonl"
    for budget in (6, 8, 10):
        torn = tear_last_completed(journal)
        out = run_graspbo(
            "run", "--resume", str(run_dir), *RUN, "--max-trials", str(budget),
            cwd=slow_objective, check=True,
        )  # fmt: skip
        assert "cut a torn last record" in out.stderr and "trials.jsonl.torn" in out.stderr
        summary = json.loads(out.stdout)
        assert summary["counts"]["complete"] == budget, out.stderr
        assert any(r["event"] == "reissued" and r["trial"] == torn for r in records(journal))
    assert_each_trial_completed_once(records(journal), 10)
    assert len((run_dir / "trials.jsonl.torn").read_bytes().splitlines()) == 3


def test_journal_check_and_repair(slow_objective: Path) -> None:
    out = run_graspbo("run", *RUN, "--max-trials", "3", cwd=slow_objective, check=True)
    run_dir = Path(json.loads(out.stdout)["run_dir"])
    check = run_graspbo("journal", "check", str(run_dir))
    assert check.returncode == 0, check.stderr
    assert "trials 3 completed, 0 failed, 0 in flight; stopped by budget" in check.stdout

    tear_last_completed(run_dir / "trials.jsonl")
    check = run_graspbo("journal", "check", str(run_dir))
    assert check.returncode == 1 and "is a torn last record" in check.stdout
    assert "2 completed, 0 failed, 1 in flight; not stopped" in check.stdout
    repair = run_graspbo("journal", "repair", str(run_dir))
    assert repair.returncode == 0 and "cut a torn last record" in repair.stdout
    assert run_graspbo("journal", "check", str(run_dir)).returncode == 0
    repair = run_graspbo("journal", "repair", str(run_dir))
    assert repair.returncode == 0 and "nothing to repair" in repair.stdout

    journal = run_dir / "trials.jsonl"
    lines = journal.read_text().splitlines(keepends=True)
    journal.write_text("".join([lines[0], "[1,2,3]\n", *lines[1:]]))
    for action in ("check", "repair"):
        bad = run_graspbo("journal", action, str(run_dir))
        assert bad.returncode == 2 and bad.stderr.count("\n") == 1, bad.stderr
        assert f"graspbo journal: error: {journal}:2 is a JSON list" in bad.stderr
    missing = run_graspbo("journal", "check", str(run_dir / "nope"))
    assert missing.returncode == 2 and "no run directory" in missing.stderr
