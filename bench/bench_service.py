"""Throughput and per-trial overhead of the distributed service, side by side in one run.

    uv run python bench/bench_service.py [--trials 80] [--repeats 3]

1. Trials per second with 1 and 2 workers on an objective that burns 50 ms of CPU per trial
   (``bench/objectives/burn.py``), strategy ``random`` (the service alone) and ``bo`` (with the
   GP's ask on the same two cores). Measured from the journal: trials completed between the
   first issue and the last completion, so worker start-up is not counted.
2. Per-trial overhead of the service over an in-process loop, on a trivial objective:
   the journal's round trip (issue to completion, as the optimiser saw it) minus the
   worker's own evaluation time, and the wall time per trial of ``graspbo run`` against
   ``run_sequential`` in one process with the same strategy and budget.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
GRASPBO = str(Path(sys.executable).with_name("graspbo"))


def run(workers: int, trials: int, strategy: str, burn_s: float, seed: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "GRASPBO_BURN_S": str(burn_s), "PYTHONPATH": str(HERE / "objectives")}
        out = subprocess.run(
            [
                GRASPBO,
                "run",
                "--objective",
                "burn:burn",
                "--strategy",
                strategy,
                "--workers",
                str(workers),
                "--max-trials",
                str(trials),
                "--seed",
                str(seed),
                "--stop-ei",
                "0",
                "--out",
                tmp,
                "--json",
                "--quiet",
                # The service alone; what the Rerun recording costs is bench_recording.py's.
                "--no-record",
            ],
            env=env,
            capture_output=True,
            text=True,
            check=False,
            cwd=tmp,
        )
        if out.returncode != 0:
            raise SystemExit(f"graspbo run exited {out.returncode}:\n{out.stderr[-4000:]}")
        summary = json.loads(out.stdout)
        records = [
            json.loads(x) for x in Path(summary["run_dir"], "trials.jsonl").read_text().splitlines()
        ]
    issued = [r["t"] for r in records if r["event"] == "issued"]
    done = [r for r in records if r["event"] == "completed"]
    span = max(r["t"] for r in done) - min(issued)
    return {
        "trials_per_s": len(done) / span,
        "s_per_trial": span / len(done),
        "overheads_ms": [1e3 * (r["round_trip_s"] - r["seconds"]) for r in done],
    }


def in_process(trials: int, strategy: str, seed: int) -> float:
    sys.path.insert(0, str(HERE / "objectives"))
    os.environ["GRASPBO_BURN_S"] = "0"
    from graspbo_common.objective import load_objective
    from graspbo_optimizer.loop import run_sequential
    from graspbo_optimizer.optimizer import BOConfig, Optimizer

    objective = load_objective("burn:burn")
    opt = Optimizer(objective.space, strategy, seed, BOConfig(stop_ei=0.0))  # type: ignore[arg-type]
    t = time.perf_counter()
    run_sequential(objective, opt, trials)
    return (time.perf_counter() - t) / trials


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--trials", type=int, default=80)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    print(
        "1. throughput, objective burning 50 ms CPU per trial "
        f"({args.trials} trials, median of {args.repeats})"
    )
    for strategy in ("random", "bo"):
        rates = {w: [] for w in (1, 2)}
        for rep in range(args.repeats):
            for w in (1, 2):  # interleaved, so drift in machine load hits both alike
                rates[w].append(run(w, args.trials, strategy, 0.05, rep)["trials_per_s"])
        one, two = statistics.median(rates[1]), statistics.median(rates[2])
        print(
            f"   strategy {strategy:6s}: 1 worker {one:6.2f} trials/s, 2 workers {two:6.2f} "
            f"trials/s, speed-up {two / one:.2f}x"
        )

    print(
        f"2. per-trial overhead, trivial objective, 1 worker, strategy random, "
        f"{4 * args.trials} trials"
    )
    overheads, service_wall, local_wall = [], [], []
    for rep in range(args.repeats):
        r = run(1, 4 * args.trials, "random", 0.0, rep)
        overheads += r["overheads_ms"]
        service_wall.append(r["s_per_trial"])
        local_wall.append(in_process(4 * args.trials, "random", rep))
    overheads.sort()
    print(
        f"   round trip minus evaluation: median {statistics.median(overheads):.3f} ms, "
        f"p90 {overheads[int(0.9 * len(overheads))]:.3f} ms"
    )
    print(
        f"   wall per trial: service {1e3 * statistics.median(service_wall):.3f} ms, "
        f"in-process {1e3 * statistics.median(local_wall):.3f} ms, difference "
        f"{1e3 * (statistics.median(service_wall) - statistics.median(local_wall)):.3f} ms"
    )


if __name__ == "__main__":
    main()
