"""An objective that raises: its trials fail, the workers stay in use, the run ends."""

from __future__ import annotations

import json
import textwrap
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from support import run_graspbo

RAISES = textwrap.dedent(
    """
    def raises(params):
        raise RuntimeError(f"no grasp at {params['a']:.3f}")

    def half(params):
        if params["a"] < 0.5:
            raise RuntimeError("left half")
        return -abs(params["a"] - 0.7)

    def limited(params):
        return {"value": -abs(params["a"] - 0.8), "feasible": params["a"] <= 0.6}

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


def test_a_spent_budget_ends_the_run_while_every_worker_is_quarantined(tmp_path: Path) -> None:
    """The only worker announces itself and never answers: three lost trials quarantine it
    for 30 s, and with the budget of 3 spent the run ends at once all the same."""
    import subprocess

    from graspbo_common import keys
    from graspbo_common.zenoh_config import session_config
    from support import GRASPBO

    from graspbo.launch import free_port

    (tmp_path / "mod.py").write_text(RAISES)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = subprocess.Popen(
        [GRASPBO, "router", "--listen", endpoint],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        with _session_when_listening(lambda: session_config("client", [endpoint])) as session:
            ghost = session.liveliness().declare_token(keys.worker_alive("ghost"))
            started = time.monotonic()
            out = run_graspbo(
                "optimizer", "--connect", endpoint, "--objective", "mod:half", "--max-trials",
                "3", "--max-attempts", "1", "--no-record", "--json", "--quiet", "--out",
                str(tmp_path / "runs"), cwd=tmp_path, timeout=60,
            )  # fmt: skip
            elapsed = time.monotonic() - started
            ghost.undeclare()
        assert "ghost failed 3 trials in a row: not used for 30 s" in out.stderr
        assert elapsed < 20, f"{elapsed:.0f} s"
        assert out.returncode == 2 and "every trial of run" in out.stderr.splitlines()[-1]
        assert json.loads(out.stdout)["counts"]["failed"] == 3
    finally:
        router.terminate()
        router.wait(timeout=10)


def _session_when_listening(config: Callable[[], Any]) -> Any:
    """A client session on a router just started: half a second was not always enough for it
    to listen on a loaded machine."""
    import zenoh

    deadline = time.monotonic() + 20
    while True:
        try:
            return zenoh.open(config())
        except zenoh.ZError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


NOT_NUMBERS = textwrap.dedent(
    """
    SPACE = {"parameters": [{"name": "a", "low": 0.0, "high": 1.0}]}

    def text(params):
        return "1.5"

    def huge(params):
        return 10**400
    """
)


def test_a_worker_takes_no_string_and_no_huge_integer_for_a_quality(tmp_path: Path) -> None:
    # S8, T4 on a worker: float("1.5") made it an observation of 1.5; 10**400 an
    # OverflowError named by its type only.
    (tmp_path / "values.py").write_text(NOT_NUMBERS)
    for function, error in [
        ("text", "objective returned str '1.5': expected a number"),
        ("huge", "objective returned an integer of 1329 bits: too large for a float"),
    ]:
        out = run_graspbo(
            "run", "--objective", f"values:{function}", "--max-trials", "2", "--workers", "1",
            "--no-record", "--quiet", "--json", cwd=tmp_path, timeout=120,
        )  # fmt: skip
        assert out.returncode == 2, out.stderr
        summary = json.loads(out.stdout)
        assert summary["best"] is None and summary["counts"]["failed"] == 2
        journal = Path(summary["run_dir"], "trials.jsonl").read_text().splitlines()
        errors = {json.loads(x)["error"] for x in journal if '"event":"failed"' in x}
        assert errors == {f"{summary['run_id'][-40:].lstrip('-.')}-w0: {error}"}, errors


def test_an_objective_that_reports_its_constraint_broken_is_learnt_and_never_the_best(
    tmp_path: Path,
) -> None:
    """A real worker serves ``{"value": v, "feasible": False}``: the journal records the
    trial as infeasible, the best grasp is a feasible one, and a resumed run reads it back."""
    (tmp_path / "mod.py").write_text(RAISES)
    out = run_graspbo(
        "run", "--objective", "mod:limited", "--max-trials", "10", "--workers", "1",
        "--stop-ei", "0", "--no-record", "--quiet", "--json", cwd=tmp_path, timeout=90,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["best"]["params"]["a"] <= 0.6
    journal = Path(summary["run_dir"], "trials.jsonl")
    done = [json.loads(x) for x in journal.read_text().splitlines()]
    done = [r for r in done if r["event"] == "completed"]
    infeasible = [r for r in done if r.get("feasible") is False]
    assert len(done) == 10 and infeasible, done
    best_feasible = max(r["value"] for r in done if r.get("feasible", True))
    assert summary["best"]["value"] == best_feasible
    again = run_graspbo(
        "run", "--resume", summary["run_dir"], "--max-trials", "11", "--stop-ei", "0",
        "--no-record", "--quiet", "--json", cwd=tmp_path, timeout=90,
    )  # fmt: skip
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["best"]["params"]["a"] <= 0.6
