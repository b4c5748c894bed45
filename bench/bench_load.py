"""Service throughput under load: N workers, a stand-alone router, M trivial trials.

    uv run python bench/bench_load.py [--workers 8] [--trials 2000] [--repeats 3]

The deployment stack (``graspbo router``, ``graspbo worker`` x N, ``graspbo optimizer`` with
deploy/etc/graspbo configs) on loopback, random search on Branin, ``--no-journal-fsync`` (an
fsync costs 0.2-4 ms here, with the disk's load, and would measure the disk). Each repeat
starts everything afresh and checks from the journal that no trial was lost or done twice.
Prints trials/s from the first request to the last result (worker start-up excluded) and the
round-trip median and p90.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ETC = REPO / "deploy" / "etc" / "graspbo"
GRASPBO = str(Path(sys.executable).with_name("graspbo"))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for(path: Path, text: str, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text(errors="replace"):
            return
        time.sleep(0.05)
    raise SystemExit(f"{path.name} never logged {text!r}")


def one_run(workers: int, trials: int, folder: Path) -> dict[str, float]:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs: list[subprocess.Popen[bytes]] = []

    def start(name: str, *argv: str) -> Path:
        log = folder / f"{name}.log"
        with log.open("ab") as out:
            procs.append(
                subprocess.Popen([GRASPBO, *argv], stdout=out, stderr=subprocess.STDOUT, env=env)
            )
        return log

    try:
        log = start(
            "router", "router", "--zenoh-config", str(ETC / "router.json5"), "--listen", endpoint
        )
        wait_for(log, "listening on")
        logs = [
            start(f"w{i}", "worker", "--zenoh-config", str(ETC / "worker.json5"), "--connect",
                  endpoint, "--id", f"bench-w{i}", "--no-warmup")
            for i in range(workers)
        ]  # fmt: skip
        for log in logs:
            wait_for(log, "serving on")
        out = subprocess.run(
            [GRASPBO, "optimizer", "--zenoh-config", str(ETC / "optimizer.json5"), "--connect",
             endpoint, "--objective", "branin", "--strategy", "random", "--max-trials",
             str(trials), "--no-journal-fsync", "--no-record", "--quiet", "--json", "--out",
             str(folder / "runs")],
            capture_output=True, text=True, check=True, env=env, timeout=600,
        )  # fmt: skip
    finally:
        for p in procs:
            p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    summary = json.loads(out.stdout)
    path = Path(summary["run_dir"]) / "trials.jsonl"
    records = [json.loads(line) for line in path.read_text().splitlines()]
    done = Counter(r["trial"] for r in records if r["event"] == "completed")
    lost = trials - len(done)
    duplicated = sum(c - 1 for c in done.values())
    first = min(r["t"] for r in records if r["event"] == "issued")
    last = max(r["t"] for r in records if r["event"] == "completed")
    round_trips = sorted(r["round_trip_s"] for r in records if r["event"] == "completed")
    return {
        "trials_per_s": trials / (last - first),
        "rt_median_ms": 1e3 * statistics.median(round_trips),
        "rt_p90_ms": 1e3 * round_trips[int(0.9 * len(round_trips))],
        "lost": lost,
        "duplicated": duplicated,
        "reissued": summary["counts"]["reissued"],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=8)
    ap.add_argument("--trials", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    results = []
    with tempfile.TemporaryDirectory(prefix="graspbo-bench-load-") as tmp:
        for i in range(args.repeats):
            folder = Path(tmp) / f"r{i}"
            folder.mkdir()
            r = one_run(args.workers, args.trials, folder)
            results.append(r)
            print(
                f"repeat {i}: {r['trials_per_s']:.0f} trials/s, round trip median "
                f"{r['rt_median_ms']:.1f} ms p90 {r['rt_p90_ms']:.1f} ms, lost {r['lost']}, "
                f"duplicated {r['duplicated']}, re-issued {r['reissued']}",
                flush=True,
            )
    rates = sorted(r["trials_per_s"] for r in results)
    print(
        f"{args.workers} workers on {os.cpu_count()} cores, {args.trials} trials x "
        f"{args.repeats}: median {statistics.median(rates):.0f} trials/s "
        f"(min {rates[0]:.0f}, max {rates[-1]:.0f}); round trip median "
        f"{statistics.median(r['rt_median_ms'] for r in results):.1f} ms, p90 "
        f"{statistics.median(r['rt_p90_ms'] for r in results):.1f} ms; lost "
        f"{sum(int(r['lost']) for r in results)}, duplicated "
        f"{sum(int(r['duplicated']) for r in results)}"
    )
    return 1 if any(r["lost"] or r["duplicated"] for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
