"""Torn journals and the ``graspbo journal`` command with the real ``graspbo`` processes."""

from __future__ import annotations

import json
from pathlib import Path

from launching import Launch, assert_each_trial_completed_once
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


def test_a_second_resume_of_a_live_run_is_refused_naming_the_holder(
    slow_objective: Path, launches: list[Launch]
) -> None:
    out = run_graspbo("run", *RUN, "--max-trials", "2", cwd=slow_objective, check=True)
    run_dir = Path(json.loads(out.stdout)["run_dir"])
    first = Launch(
        slow_objective, "--resume", str(run_dir), *RUN, "--max-trials", "14", sleep_s=0.6
    )
    launches.append(first)
    first.wait_for(lambda r: any(x["event"] == "resumed" for x in r), what="the first resume")
    endpoint = next(p["endpoint"] for p in first.processes() if p["role"] == "router+optimizer")
    second = run_graspbo("run", "--resume", str(run_dir), *RUN, "--max-trials", "16")
    optimizer = run_graspbo(
        "optimizer", "--resume", str(run_dir), "--connect", endpoint, "--quiet", "--json",
        "--no-record",
    )  # fmt: skip
    for cmd, refused in (("run", second), ("optimizer", optimizer)):
        assert refused.returncode == 2, refused.stderr
        assert refused.stderr.startswith(f"graspbo {cmd}: error: run {run_dir} is in use by "), (
            refused.stderr
        )
        assert f"process {first.proc.pid} " in refused.stderr
    assert first.wait() == 0
    assert_each_trial_completed_once(records(run_dir / "trials.jsonl"), 14)
    assert [
        r["max_trials"] for r in records(run_dir / "trials.jsonl") if r["event"] == "resumed"
    ] == [14]


def test_a_journal_corrupt_in_its_middle_is_salvaged_into_a_new_run_that_resumes(
    tmp_path: Path,
) -> None:
    # C8 of issue 30: a corrupt middle record had no way out, and its message sent the user to
    # `journal check`, which only repeated it.
    run = ["--objective", "branin", "--workers", "1", "--no-record", "--quiet"]
    done = run_graspbo("run", *run, "--max-trials", "6", "--out", "runs", "--run-id", "r1",
                       cwd=tmp_path, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr
    journal = tmp_path / "runs" / "r1" / "trials.jsonl"
    lines = journal.read_bytes().split(b"\n")
    bad = next(i for i, line in enumerate(lines) if b'"event":"completed"' in line) + 2
    lines[bad] = lines[bad].replace(b'"trial":', b'"trail":', 1)  # fails its checksum
    corrupt = b"\n".join(lines)
    journal.write_bytes(corrupt)

    refused = run_graspbo("run", "--resume", "runs/r1", cwd=tmp_path, timeout=60)
    assert refused.returncode == 2 and "journal repair --salvage RUN_DIR" in refused.stderr
    salvaged = run_graspbo("journal", "repair", "--salvage", "runs/r1", cwd=tmp_path)
    assert salvaged.returncode == 0, salvaged.stderr
    assert f"salvaged {bad} records before it into runs/r1-salvaged/trials.jsonl" in (
        salvaged.stdout
    )
    assert journal.read_bytes() == corrupt  # the original is left as it was
    copy = (tmp_path / "runs" / "r1-salvaged" / "trials.jsonl").read_bytes()
    assert copy == b"\n".join(lines[:bad]) + b"\n"
    resumed = run_graspbo("run", "--resume", "runs/r1-salvaged", *run[4:], "--max-trials", "8",
                          cwd=tmp_path, timeout=300)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    summary = json.loads((tmp_path / "runs" / "r1-salvaged" / "summary.json").read_text())
    assert summary["counts"]["trials"] == summary["counts"]["complete"] == 8
    again = run_graspbo("journal", "repair", "--salvage", "runs/r1", cwd=tmp_path)
    assert again.returncode == 2 and "--into runs/r1-salvaged exists" in again.stderr
