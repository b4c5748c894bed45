"""An objective that raises: its trials fail, the workers stay in use, the run ends."""

from __future__ import annotations

import json
import textwrap
import time
from pathlib import Path

from support import run_graspbo

RAISES = textwrap.dedent(
    """
    def raises(params):
        raise RuntimeError(f"no grasp at {params['a']:.3f}")

    def half(params):
        if params["a"] < 0.5:
            raise RuntimeError("left half")
        return -abs(params["a"] - 0.7)

    SPACE = {"parameters": [{"name": "a", "low": 0.0, "high": 1.0}]}
    """
)


def test_an_objective_that_always_raises_fails_each_trial_once_and_ends_in_seconds(
    tmp_path: Path,
) -> None:
    (tmp_path / "mod.py").write_text(RAISES)
    started = time.monotonic()
    out = run_graspbo(
        "run", "--objective", "mod:raises", "--max-trials", "4", "--workers", "2", "--no-record",
        "--quiet", "--json", cwd=tmp_path, timeout=60,
    )  # fmt: skip
    elapsed = time.monotonic() - started
    assert elapsed < 20, f"{elapsed:.0f} s"
    assert out.returncode == 2, out.stderr
    summary = json.loads(out.stdout)
    journal = Path(summary["run_dir"], "trials.jsonl")
    assert out.stderr.splitlines()[-1] == (
        f"graspbo run: error: every trial of run {summary['run_id']} failed (4 of them); "
        f"the errors are in {journal.relative_to(tmp_path)}"
    )
    assert "not used for" not in out.stderr  # no worker was quarantined
    assert summary["stopped_by"] == "budget"
    assert summary["counts"] == {
        "trials": 4, "complete": 0, "failed": 4, "reissued": 0, "in_flight": 0
    }  # fmt: skip
    records = [json.loads(x) for x in journal.read_text().splitlines()]
    failed = [r for r in records if r["event"] == "failed"]
    assert sorted(r["trial"] for r in failed) == [0, 1, 2, 3]
    assert all("RuntimeError: no grasp at" in r["error"] for r in failed)
    assert all(r["attempt"] == 0 for r in failed)


def test_a_run_with_some_failed_trials_exits_zero(tmp_path: Path) -> None:
    (tmp_path / "mod.py").write_text(RAISES)
    out = run_graspbo(
        "run", "--objective", "mod:half", "--max-trials", "8", "--workers", "1", "--stop-ei", "0",
        "--no-record", "--quiet", "--json", cwd=tmp_path, timeout=60,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    counts = json.loads(out.stdout)["counts"]
    assert counts["complete"] + counts["failed"] == 8 and counts["reissued"] == 0
    assert counts["complete"] > 0 and counts["failed"] > 0
