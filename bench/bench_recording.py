"""What the Rerun recording costs: the default run with and without it, side by side.

    uv run python bench/bench_recording.py [--repeats 5] [--trials 60] [--object mug]
        [--dims 2 | --dims distance_m,offset_m,lateral_m,elevation_rad,roll_rad,spread_rad]

Runs ``graspbo run --object mug --max-trials 60 --workers 2 --stop-ei 0`` (the default run,
held to its full budget so every run does the same number of trials), alternating
``--no-record`` with recording (``--record-every`` 1, the default, and optionally others),
and prints the median and p90 of the command's wall time and of the service's own run time
(``summary.json``: first ask to stop, without process start-up), the ratio of the medians,
and the recording's size. Goal: recording costs at most 10 % of the default run.
``--dims`` times another grasp space (with more than two parameters the maps are slices
through the incumbent, ``docs/recording.md``).
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GRASPBO = str(Path(sys.executable).with_name("graspbo"))


def run_once(out: Path, run_id: str, args: argparse.Namespace, extra: list[str]) -> dict:
    command = [
        GRASPBO,
        "run",
        "--object",
        args.object,
        "--max-trials",
        str(args.trials),
        "--workers",
        "2",
        "--stop-ei",
        "0",
        "--seed",
        str(args.seed),
        "--dims",
        args.dims,
        "--out",
        str(out),
        "--run-id",
        run_id,
        "--quiet",
        "--json",
        *extra,
    ]
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    wall_s = time.perf_counter() - started
    if done.returncode != 0:
        logs = "".join(
            f"\n--- {log}\n" + log.read_text()[-2000:]
            for log in sorted((out / run_id / "workers").glob("*.log"))
        )
        raise SystemExit(
            f"{' '.join(command)} exited {done.returncode} (run folder kept):\n{done.stderr}{logs}"
        )
    summary = json.loads(done.stdout)
    recording = out / run_id / "recording.rrd"
    return {
        "wall_s": wall_s,
        "service_s": summary["seconds"],
        "complete": summary["counts"]["complete"],
        "rrd_bytes": recording.stat().st_size if recording.exists() else 0,
    }


def p90(values: list[float]) -> float:
    return (
        statistics.quantiles(values, n=10, method="inclusive")[-1] if len(values) > 1 else values[0]
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--trials", type=int, default=60)
    parser.add_argument("--object", default="mug")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--dims", default="2", help="grasp parameters, as `graspbo run --dims`")
    parser.add_argument(
        "--record-every",
        type=int,
        nargs="*",
        default=[1],
        metavar="K",
        help="recorded variants to time (default: 1, the default --record-every)",
    )
    args = parser.parse_args()
    variants: dict[str, list[str]] = {"no recording": ["--no-record"]}
    for k in args.record_every:
        variants[f"recording, every {k}"] = ["--record-every", str(k)]
    results: dict[str, list[dict]] = {name: [] for name in variants}
    tmp = tempfile.mkdtemp(prefix="bench-recording-")
    for r in range(args.repeats):
        # Alternate the variants so that drift in the shared machine hits both alike.
        order = list(variants) if r % 2 == 0 else list(reversed(variants))
        for name in order:
            run_id = f"{name.replace(' ', '').replace(',', '-')}-{r}"
            res = run_once(Path(tmp), run_id, args, variants[name])
            results[name].append(res)
            print(
                f"repeat {r} {name:>22}: wall {res['wall_s']:6.2f} s, service "
                f"{res['service_s']:6.2f} s, {res['complete']} trials, "
                f"{res['rrd_bytes'] / 1e6:.2f} MB",
                flush=True,
            )
    shutil.rmtree(tmp)
    base_wall = statistics.median(x["wall_s"] for x in results["no recording"])
    base_service = statistics.median(x["service_s"] for x in results["no recording"])
    print(
        f"\ngraspbo run --object {args.object} --dims {args.dims} --max-trials {args.trials} "
        f"--workers 2 --stop-ei 0, {args.repeats} repeats"
    )
    print(
        f"{'variant':>22}  {'wall median':>11}  {'wall p90':>8}  {'ratio':>6}  "
        f"{'service median':>14}  {'service p90':>11}  {'ratio':>6}  {'rrd MB':>6}"
    )
    for name, rows in results.items():
        wall = [x["wall_s"] for x in rows]
        service = [x["service_s"] for x in rows]
        size = statistics.median(x["rrd_bytes"] for x in rows) / 1e6
        print(
            f"{name:>22}  {statistics.median(wall):10.2f}s  {p90(wall):7.2f}s  "
            f"{statistics.median(wall) / base_wall:6.3f}  {statistics.median(service):13.2f}s  "
            f"{p90(service):10.2f}s  {statistics.median(service) / base_service:6.3f}  "
            f"{size:6.2f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
