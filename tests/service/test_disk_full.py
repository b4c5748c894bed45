"""A full disk under a real run: a small tmpfs as --out, filled by the run itself."""

from __future__ import annotations

import json
import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
from graspbo_optimizer.journal import scan_journal
from launching import assert_each_trial_completed_once
from support import GRASPBO, run_graspbo

RUN = ("--objective", "slow:quality", "--workers", "2", "--stop-ei", "0", "--quiet")


@pytest.fixture
def small_disk(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[Path]:
    """A tmpfs that a run fills in some 50 trials: 48 kB for the journal alone, 600 kB
    when the recording (the faster writer) shares it."""
    target = tmp_path / "disk"
    target.mkdir()
    size = "600k" if request.node.callspec.params["record"] else "48k"
    mount = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(target)],
        capture_output=True,
        text=True,
        check=False,
    )
    if mount.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {mount.stderr.strip()}")
    try:
        yield target
    finally:
        subprocess.run(["umount", "-l", str(target)], check=False)


def grow(disk: Path) -> None:
    subprocess.run(["mount", "-o", "remount,size=8m", str(disk)], check=True)


@pytest.mark.parametrize("record", [False, True], ids=["journal", "journal-and-recording"])
def test_a_full_disk_stops_the_run_cleanly_and_it_resumes(
    small_disk: Path, slow_objective: Path, record: bool
) -> None:
    env_sleep = {**os.environ, "GRASPBO_TEST_SLEEP_S": "0.005"}
    args = [*RUN, "--out", str(small_disk), "--run-id", "full", "--max-trials", "1000"]
    if not record:
        args.append("--no-record")
    out = subprocess.run(
        [GRASPBO, "run", *args],
        cwd=slow_objective,
        env=env_sleep,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    run_dir = small_disk / "full"
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr
    last = out.stderr.splitlines()[-1]
    assert last.startswith("graspbo run: error: the run stopped: cannot write the ")
    assert "No space left on device (ENOSPC)" in last
    assert last.endswith(f"free space, then `graspbo run --resume {run_dir}`")
    if record:
        assert f"the recording {run_dir / 'recording.rrd'} is incomplete" in last
        assert "recording.rrd is complete" not in out.stderr
    # The journal ends with a whole record: nothing torn, nothing to cut.
    scan = scan_journal(run_dir / "trials.jsonl")
    assert not scan.tail and not scan.needs_newline
    done = sum(r["event"] == "completed" for r in scan.records)
    assert f"{done} trials complete are in the journal" in last
    # C1 of issue 30: the error was the last of six lines (Rerun's coloured Rust log lines
    # and the writer's), and the summary counted in flight a trial the journal did not have.
    assert out.stderr.count("\n") == 1 and "\x1b[" not in out.stderr, out.stderr
    summary_state = "summary.json written" if "summary.json written" in last else None
    if summary_state:
        summary = json.loads((run_dir / "summary.json").read_text())
        assert summary["stopped_by"] == "journal write failed"
        issued = {r["trial"] for r in scan.records if r["event"] in ("issued", "reissued")}
        ended = {r["trial"] for r in scan.records if r["event"] in ("completed", "failed")}
        assert summary["counts"]["in_flight"] == len(issued - ended)
        assert summary["counts"]["trials"] == len(issued)
    else:
        assert "summary.json not written (No space left on device)" in last
        assert not list(run_dir.glob("summary.json*.partial"))

    grow(small_disk)
    total = len({r["trial"] for r in scan.records if r["event"] == "issued"}) + 3
    resumed = run_graspbo(
        "run", "--resume", str(run_dir), "--max-trials", str(total), "--workers", "2",
        "--no-record", "--quiet", cwd=slow_objective,
    )  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    records = [json.loads(x) for x in (run_dir / "trials.jsonl").read_text().splitlines()]
    assert_each_trial_completed_once(records, total)
