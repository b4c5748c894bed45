"""Grasp worker benchmark: time of one evaluation per object, and a 101 x 101 scan.

    uv run python bench/bench_worker.py                 # evaluations + the mug scan
    uv run python bench/bench_worker.py --scan all      # + every object's scan
    uv run python bench/bench_worker.py --scan none --n 200 --repeats 5
    uv run python bench/bench_worker.py --hand parallel # the parallel-jaw gripper

Evaluations: ``--n`` grasps drawn uniformly (seeded) from each object's 2-D space
(``distance_m``, ``offset_m``) for ``--hand`` (default barrett) in one process, after one
warm-up per object (first use loads the mesh), in ``--repeats`` rounds over all objects.
Prints the median over all rounds and the range of the per-round medians (the machine is
shared), p90 and the touching / no contact / backed-off start counts. Scan: ``graspbo scan``
wall time on ``--workers`` processes (default 2, the machine's cores). Goal: <= 5 ms median
per evaluation, <= 60 s per scan.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def bench_evaluations(n: int, seed: int, repeats: int, hand: str) -> None:
    from graspbo_common.objects import OBJECT_NAMES, grasp_space
    from graspbo_worker.simulator import GraspSimulator

    rng = np.random.default_rng(seed)
    sim = GraspSimulator()
    points = {}
    for name in OBJECT_NAMES:
        space = grasp_space(name, 2, hand=hand)
        points[name] = [space.from_unit(u) for u in rng.random((n, space.dim))]
        sim.evaluate(name, points[name][0], hand=hand)  # warm-up: mesh and hand load
    # Round k times the same grasps on every object in turn: a burst of load on this shared
    # machine then hits every object alike, and the median over rounds discards it.
    times: dict[str, list[float]] = {name: [] for name in OBJECT_NAMES}
    kinds: dict[str, list[int]] = {name: [0, 0, 0] for name in OBJECT_NAMES}
    for round_ in range(repeats):
        for name in OBJECT_NAMES:
            for params in points[name]:
                start = time.perf_counter()
                outcome = sim.evaluate(name, params, hand=hand)
                times[name].append(time.perf_counter() - start)
                if round_ == 0:
                    kinds[name][2 if outcome.collision else (0 if outcome.n_contacts else 1)] += 1
    print(
        f"one evaluation, {hand} hand, {n} uniform 2-D grasps per object (seed {seed}), "
        f"{repeats} rounds, CPU: {_cpu()}"
    )
    print(
        f"{'object':15s} {'median ms':>9s} {'rounds':>17s} {'p90 ms':>8s} {'max ms':>8s}"
        "  touch/none/backed off"
    )
    medians = []
    for name in OBJECT_NAMES:
        t = np.array(times[name]) * 1e3
        per_round = [float(np.median(r)) for r in t.reshape(repeats, n)]
        medians.append(np.median(t))
        spread = f"{min(per_round):.2f}..{max(per_round):.2f}"
        print(
            f"{name:15s} {np.median(t):9.2f} {spread:>17s} {np.percentile(t, 90):8.2f} "
            f"{t.max():8.2f}  {kinds[name][0]}/{kinds[name][1]}/{kinds[name][2]}"
        )
    print(f"{'all objects':15s} {np.median(medians):9.2f} (median of the medians)")
    sim.close()


def _cpu() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return "unknown"


def bench_scan(objects: list[str], workers: int, grid: int, hand: str) -> None:
    for name in objects:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "scan.npz"
            start = time.perf_counter()
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "graspbo.cli",
                    "scan",
                    "--object",
                    name,
                    "--grid",
                    str(grid),
                    "--workers",
                    str(workers),
                    "--out",
                    str(out),
                    "--hand",
                    hand,
                ],
                check=True,
                stderr=subprocess.DEVNULL,
            )
            wall = time.perf_counter() - start
        print(f"scan {name:15s} {grid}x{grid} ({hand}) on {workers} processes: {wall:6.1f} s wall")


def main() -> int:
    from graspbo_common.objects import OBJECT_NAMES

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=300, help="evaluations per object")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scan", default="mug", help="object, 'all' or 'none'")
    parser.add_argument("--grid", type=int, default=101)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3, help="rounds over all objects")
    parser.add_argument("--hand", default="barrett", help="barrett | parallel")
    args = parser.parse_args()
    bench_evaluations(args.n, args.seed, args.repeats, args.hand)
    if args.scan != "none":
        objects = list(OBJECT_NAMES) if args.scan == "all" else [args.scan]
        bench_scan(objects, args.workers, args.grid, args.hand)
    return 0


if __name__ == "__main__":
    sys.exit(main())
