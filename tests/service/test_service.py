"""The distributed service with real processes, real Zenoh on loopback, real signals."""

from __future__ import annotations

import json
import os
import signal
import time
from collections import Counter
from pathlib import Path

from launching import Launch, assert_each_trial_completed_once, completed, in_flight_on, pid_alive
from support import GRASPBO, run_graspbo

RUN = ("--objective", "slow:quality", "--workers", "2", "--stop-ei", "0", "--quiet", "--json")


def test_two_workers_complete_the_run_with_unique_trials(slow_objective: Path) -> None:
    out = run_graspbo("run", *RUN, "--max-trials", "12", cwd=slow_objective, check=True)
    summary = json.loads(out.stdout)
    assert summary["stopped_by"] == "budget"
    assert summary["counts"]["complete"] == 12
    run_dir = Path(summary["run_dir"])
    records = [json.loads(x) for x in (run_dir / "trials.jsonl").read_text().splitlines()]
    assert records[0]["event"] == "run" and records[-1]["event"] == "stopped"
    assert_each_trial_completed_once(records, 12)
    assert len({r["worker"] for r in completed(records)}) == 2  # both workers did trials
    assert json.loads((run_dir / "summary.json").read_text())["best"] == summary["best"]
    # The reported grasp is the best observation by default, in the summary and the journal.
    assert summary["incumbent"] == {**summary["best"], "rule": "observed"}
    assert records[-1]["incumbent"] == summary["incumbent"]


def test_sigkill_of_a_worker_mid_trial_loses_and_duplicates_nothing(
    slow_objective: Path, launches: list[Launch]
) -> None:
    launch = Launch(slow_objective, *RUN, "--max-trials", "14", sleep_s=0.4)
    launches.append(launch)
    launch.wait_for(lambda r: len(completed(r)) >= 3, what="three trials")
    victim = launch.workers()[0]
    # A trial issued within the last 0.15 s of its 0.4 s: still running when the signal lands.
    records = launch.wait_for(
        lambda r: in_flight_on(r, victim["id"], issued_within_s=0.15) is not None,
        what="a trial just issued to the victim",
    )
    trial = in_flight_on(records, victim["id"])
    os.kill(victim["pid"], signal.SIGKILL)
    assert launch.wait() == 0
    records = launch.journal()
    assert_each_trial_completed_once(records, 14)
    reissues = [r for r in records if r["event"] == "reissued" and r["trial"] == trial]
    assert reissues and reissues[0]["worker"] != victim["id"]
    assert reissues[0]["attempt"] == 1


def test_a_frozen_worker_is_noticed_and_its_trial_reissued_within_two_seconds(
    slow_objective: Path, launches: list[Launch]
) -> None:
    launch = Launch(slow_objective, *RUN, "--max-trials", "12", sleep_s=0.4)
    launches.append(launch)
    launch.wait_for(lambda r: len(completed(r)) >= 2, what="two trials")
    victim = launch.workers()[1]
    # A trial issued within the last 0.15 s of its 0.4 s: still running when the signal lands.
    records = launch.wait_for(
        lambda r: in_flight_on(r, victim["id"], issued_within_s=0.15) is not None,
        what="a trial just issued to the victim",
    )
    trial = in_flight_on(records, victim["id"])
    os.kill(victim["pid"], signal.SIGSTOP)
    stopped_at = time.time()
    try:
        records = launch.wait_for(
            lambda r: any(x["event"] == "reissued" and x["trial"] == trial for x in r),
            timeout=10,
            what="the re-issue",
        )
    finally:
        os.kill(victim["pid"], signal.SIGCONT)
    reissue = next(x for x in records if x["event"] == "reissued" and x["trial"] == trial)
    assert reissue["t"] - stopped_at < 2.0, reissue["t"] - stopped_at
    assert launch.wait() == 0
    assert_each_trial_completed_once(launch.journal(), 12)


def test_resume_after_sigkill_of_the_optimiser_keeps_every_earlier_trial(
    slow_objective: Path, launches: list[Launch]
) -> None:
    launch = Launch(slow_objective, *RUN, "--max-trials", "16", sleep_s=0.2)
    launches.append(launch)
    launch.wait_for(lambda r: len(completed(r)) >= 5, what="five trials")
    workers = launch.workers()
    os.kill(launch.proc.pid, signal.SIGKILL)
    launch.proc.wait(timeout=10)
    before = {r["trial"]: r["value"] for r in completed(launch.journal())}
    # The workers of a dead launcher end by themselves.
    deadline = time.monotonic() + 10
    while any(pid_alive(w["pid"]) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(pid_alive(w["pid"]) for w in workers)

    run_dir = launch.run_dir()
    resumed = Launch(
        slow_objective,
        "--resume",
        str(run_dir),
        "--workers",
        "2",
        "--quiet",
        "--json",
        sleep_s=0.05,
    )
    launches.append(resumed)
    assert resumed.wait() == 0
    records = launch.journal()
    assert_each_trial_completed_once(records, 16)
    after = {r["trial"]: r["value"] for r in completed(records)}
    assert all(after[k] == v for k, v in before.items())
    assert any(r["event"] == "resumed" for r in records)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["counts"]["complete"] == 16 and summary["stopped_by"] == "budget"


def test_standalone_router_and_worker_serve_two_runs(slow_objective: Path, launches) -> None:
    import subprocess

    from support import GRASPBO

    from graspbo.launch import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = {**os.environ, "GRASPBO_TEST_SLEEP_S": "0.01"}
    procs = [
        subprocess.Popen(
            [GRASPBO, "router", "--listen", endpoint],
            cwd=slow_objective,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        time.sleep(0.5)
        procs.append(
            subprocess.Popen(
                [
                    GRASPBO,
                    "worker",
                    "--connect",
                    endpoint,
                    "--id",
                    "standalone",
                    "--no-warmup",
                    "--allow",
                    "slow:quality",
                ],
                cwd=slow_objective,
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        for seed in ("1", "2"):
            out = run_graspbo(
                "optimizer",
                "--connect",
                endpoint,
                "--objective",
                "slow:quality",
                "--max-trials",
                "6",
                "--seed",
                seed,
                "--json",
                "--quiet",
                cwd=slow_objective,
                check=True,
                timeout=120,
            )
            summary = json.loads(out.stdout)
            assert summary["counts"]["complete"] == 6
            assert summary["workers_seen"] == ["standalone"]
        assert procs[1].poll() is None  # still serving after both runs
    finally:
        for p in reversed(procs):
            p.terminate()
            p.wait(timeout=10)


def test_ctrl_c_leaves_a_consistent_journal_and_no_process(
    slow_objective: Path, launches: list[Launch]
) -> None:
    launch = Launch(slow_objective, *RUN, "--max-trials", "30", sleep_s=0.2)
    launches.append(launch)
    launch.wait_for(lambda r: len(completed(r)) >= 4, what="four trials")
    workers = launch.workers()
    os.kill(launch.proc.pid, signal.SIGINT)
    assert launch.wait(timeout=30) == 130
    run_dir = launch.run_dir()
    lines = (run_dir / "trials.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines]  # every line is whole
    done = Counter(r["trial"] for r in completed(records))
    assert max(done.values()) == 1
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["stopped_by"] == "interrupted"
    assert summary["counts"]["complete"] == len(done)
    time.sleep(0.5)
    assert not any(pid_alive(w["pid"]) for w in workers)


def test_a_closed_terminal_ends_the_run_as_ctrl_c_does_with_its_summary(
    slow_objective: Path, launches: list[Launch]
) -> None:
    # C5: SIGHUP's default action killed `run` at once: no message, no summary.json.
    launch = Launch(slow_objective, *RUN, "--max-trials", "30", sleep_s=0.2)
    launches.append(launch)
    launch.wait_for(lambda r: len(completed(r)) >= 2, what="two trials")
    workers = launch.workers()
    os.kill(launch.proc.pid, signal.SIGHUP)
    assert launch.wait(timeout=30) == 130
    summary = json.loads((launch.run_dir() / "summary.json").read_text())
    assert summary["stopped_by"] == "interrupted"
    printed = (slow_objective / "launch.log").read_text().splitlines()
    assert json.loads(printed[-1])["run_id"] == summary["run_id"]  # the summary, printed
    time.sleep(0.5)
    assert not any(pid_alive(w["pid"]) for w in workers)


def test_a_recording_writer_killed_at_its_start_is_not_called_incomplete(
    slow_objective: Path, launches: list[Launch]
) -> None:
    # C4: "recording.rrd is incomplete" named a file that was never created. The writer
    # takes about half a second to import Rerun before it creates the file: killed as soon
    # as it is listed, it has written nothing.
    launch = Launch(slow_objective, *RUN, "--max-trials", "4", sleep_s=0.2)
    launches.append(launch)
    deadline = time.monotonic() + 60
    while not (writers := [p for p in launch.processes() if p["role"] == "recording-writer"]):
        assert time.monotonic() < deadline, "no recording writer was listed"
        time.sleep(0.01)
    os.kill(writers[0]["pid"], signal.SIGKILL)
    assert launch.wait(timeout=60) == 0
    log = (slow_objective / "launch.log").read_text()
    path = launch.run_dir() / "recording.rrd"
    if path.exists():  # the writer was quicker than the kill: its file is cut short
        assert f"the recording {path.relative_to(slow_objective)} is incomplete" in log, log
    else:
        assert "incomplete" not in log, log
        assert "no recording was written: its writer failed before creating " in log, log


def test_a_reply_that_misses_its_deadline_is_reissued_then_the_trial_fails(
    slow_objective: Path,
) -> None:
    import subprocess

    env = {**os.environ, "GRASPBO_TEST_SLEEP_S": "1.5"}
    out = subprocess.run(
        [
            GRASPBO,
            "run",
            *RUN,
            "--max-trials",
            "2",
            "--trial-timeout",
            "0.5",
            "--max-attempts",
            "2",
        ],
        cwd=slow_objective,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    # Every trial failed: the summary still comes, then a one-line error and a non-zero exit.
    assert out.returncode == 2, out.stderr
    assert out.stderr.splitlines()[-1].startswith("graspbo run: error: every trial of run ")
    summary = json.loads(out.stdout)
    journal = Path(summary["run_dir"], "trials.jsonl")
    records = [json.loads(x) for x in journal.read_text().splitlines()]
    reissued = [r for r in records if r["event"] == "reissued"]
    failed = [r for r in records if r["event"] == "failed"]
    assert {r["trial"] for r in failed} == {0, 1}
    assert all("deadline" in r["reason"] for r in reissued)
    assert all("gave up after 2 attempts" in r["error"] for r in failed)
    assert not completed(records)  # the late replies were dropped


def test_one_worker_runs_the_same_trials_as_the_in_process_loop(tmp_path: Path) -> None:
    def service_params() -> list[dict[str, float]]:
        out = run_graspbo(
            "run",
            "--objective",
            "branin",
            "--workers",
            "1",
            "--seed",
            "3",
            "--max-trials",
            "8",
            "--stop-ei",
            "0",
            "--quiet",
            "--json",
            cwd=tmp_path,
            check=True,
        )
        journal = Path(json.loads(out.stdout)["run_dir"], "trials.jsonl")
        records = [json.loads(x) for x in journal.read_text().splitlines()]
        return [r["params"] for r in records if r["event"] == "issued"]

    first = service_params()
    assert first == service_params()
    local = run_graspbo(
        "optimize",
        "--objective",
        "branin",
        "--seed",
        "3",
        "--trials",
        "8",
        "--stop-ei",
        "0",
        "--json",
        cwd=tmp_path,
        check=True,
    )
    assert first == [t["params"] for t in json.loads(local.stdout)["trials"]]
