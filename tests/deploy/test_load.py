"""Load: 8 workers on this machine's 2 cores serve 2 000 trials through a stand-alone router.

The stack is the deployment one (``graspbo router``, ``graspbo worker``, ``graspbo optimizer``
with the deploy/etc/graspbo configs) on loopback, with random search on Branin so that the
service itself is what is measured. ``--no-journal-fsync``: the journal is flushed, not fsynced
(an fsync costs 0.2-4 ms here, with the disk's load, and would measure the disk). Lost and
duplicated trials are counted from the journal. ``bench/bench_load.py`` repeats this and
prints medians.
"""

from __future__ import annotations

import json
import statistics
import subprocess
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest
from deploy.deployment import DEPLOY, Services, assert_each_trial_completed_once, read_journal
from support import GRASPBO

from graspbo.launch import free_port

WORKERS = 8
TRIALS = 2000
ETC = DEPLOY / "etc" / "graspbo"


@pytest.fixture
def services(tmp_path: Path) -> Iterator[Services]:
    s = Services(tmp_path, env={"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"})
    try:
        yield s
    finally:
        s.end_all()


def test_eight_workers_serve_2000_trials_with_none_lost_and_none_duplicated(
    services: Services,
) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    services.start(
        "router", "router", "--zenoh-config", str(ETC / "router.json5"), "--listen", endpoint
    )
    services.wait_for_log("router", "listening on")
    for i in range(WORKERS):
        services.start(
            f"w{i}",
            "worker",
            "--zenoh-config",
            str(ETC / "worker.json5"),
            "--connect",
            endpoint,
            "--id",
            f"load-w{i}",
            "--no-warmup",
        )
    for i in range(WORKERS):
        services.wait_for_log(f"w{i}", "serving on")
    proc = subprocess.run(
        [
            GRASPBO,
            "optimizer",
            "--zenoh-config",
            str(ETC / "optimizer.json5"),
            "--connect",
            endpoint,
            "--objective",
            "branin",
            "--strategy",
            "random",
            "--max-trials",
            str(TRIALS),
            "--no-journal-fsync",
            "--no-record",
            "--quiet",
            "--json",
            "--out",
            str(services.cwd / "runs"),
        ],
        capture_output=True,
        text=True,
        timeout=150,
        check=False,
        env=services.env,
    )
    assert proc.returncode == 0, proc.stderr[-3000:] + services.logs()
    summary = json.loads(proc.stdout)
    assert summary["counts"]["complete"] == TRIALS
    assert summary["counts"]["failed"] == 0

    records = read_journal(Path(summary["run_dir"]) / "trials.jsonl")
    assert_each_trial_completed_once(records, TRIALS)
    issued = Counter(r["trial"] for r in records if r["event"] == "issued")
    assert sorted(issued) == list(range(TRIALS)) and set(issued.values()) == {1}
    assert records[-1]["event"] == "stopped"

    # Throughput while serving: first request out to last result in (worker start-up excluded).
    first = min(r["t"] for r in records if r["event"] == "issued")
    last = max(r["t"] for r in records if r["event"] == "completed")
    per_worker = Counter(r["worker"] for r in records if r["event"] == "completed")
    round_trips = sorted(r["round_trip_s"] for r in records if r["event"] == "completed")
    print(
        f"{TRIALS} trials on {len(per_worker)} workers in {last - first:.2f} s: "
        f"{TRIALS / (last - first):.0f} trials/s; round trip median "
        f"{1e3 * statistics.median(round_trips):.1f} ms, p90 "
        f"{1e3 * round_trips[int(0.9 * len(round_trips))]:.1f} ms; "
        f"trials per worker {min(per_worker.values())}..{max(per_worker.values())}; "
        f"whole run {summary['seconds']:.1f} s"
    )
    assert len(per_worker) == WORKERS  # every worker took part
