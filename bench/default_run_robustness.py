"""Does the default run's reported grasp survive execution? `graspbo run` with its defaults on
each object and seed, and the robust report every run prints (32 executions under the paper's
2 mm / 0.02 rad pose noise).

    uv run python bench/default_run_robustness.py                      # 7 objects x 10 seeds
    uv run python bench/default_run_robustness.py --objects mug --seeds 3 --physics kinematic

Per object: the median over seeds of the robust mean over the noise-free quality of the
reported grasp, the median force-closure share of its executions, how many runs were
fragile, and the medians of trials and wall time. Issue 24's goal for the defaults: robust
mean >= 90 % of the noise-free quality and force closure in >= 95 % of the executions (the
medians, on every object). ``--physics`` and any ``--extra`` options are passed to every run.
Runs go two at a time (two workers each, the machine's cores); the runs' folders are kept
under ``--out`` (not committed).
"""

from __future__ import annotations

import argparse
import json
import shlex
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

OBJECTS = ("sphere", "wine_glass", "cylinder", "mug", "cuboid", "rotated_cuboid", "star_prism")


def one_run(obj: str, seed: int, args: argparse.Namespace) -> dict[str, Any]:
    command = [
        sys.executable, "-m", "graspbo.cli", "run", "--object", obj, "--seed", str(seed),
        "--json", "--quiet", "--no-record", "--out", str(args.out),
        "--run-id", f"{args.physics}-{obj}-s{seed}", "--physics", args.physics,
        *shlex.split(args.extra),
    ]  # fmt: skip
    run_dir = args.out / f"{args.physics}-{obj}-s{seed}"
    if run_dir.exists():
        import shutil

        shutil.rmtree(run_dir)
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, timeout=3600, check=False)
    if done.returncode != 0:
        tail = " | ".join(done.stderr.strip().splitlines()[-2:])
        return {"object": obj, "seed": seed, "error": f"exit {done.returncode}: {tail}"}
    summary = json.loads(done.stdout)
    return {
        "object": obj,
        "seed": seed,
        "wall_s": time.perf_counter() - started,
        "trials": sum(summary["counts"].get(k, 0) for k in ("complete", "failed")),
        "robust": summary.get("robust") or {},
    }


def row(obj: str, runs: list[dict[str, Any]]) -> str:
    good = [r for r in runs if "error" not in r and "mean" in r["robust"]]
    if not good:
        return f"| {obj} | no run finished | | | | |"
    ratios = [
        r["robust"]["mean"] / r["robust"]["noise_free"]
        for r in good
        if r["robust"]["noise_free"] > 0
    ]
    closure = [r["robust"]["force_closure_share"] for r in good]
    fragile = sum(bool(r["robust"].get("fragile")) for r in good)
    ratio = f"{100 * statistics.median(ratios):.0f} %" if ratios else "n/a (Q <= 0)"
    errors = len(runs) - len(good)
    return (
        f"| {obj} | {ratio} | {100 * statistics.median(closure):.0f} % | {fragile} / "
        f"{len(good)} | {statistics.median(r['trials'] or 0 for r in good):.0f} | "
        f"{statistics.median(r['wall_s'] for r in good):.0f} s |"
        + (f" {errors} runs failed |" if errors else " |")
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", default=",".join(OBJECTS))
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--physics", default="dynamic", help="dynamic | kinematic")
    parser.add_argument("--extra", default="", help="more `graspbo run` options, quoted")
    parser.add_argument("--parallel", type=int, default=2, help="runs at a time")
    parser.add_argument("--out", type=Path, default=Path("runs/bench-robustness"))
    parser.add_argument("--json", type=Path, default=None, help="also write every run here")
    args = parser.parse_args()
    objects = args.objects.split(",")
    jobs = [(o, s) for o in objects for s in range(args.seeds)]
    with ThreadPoolExecutor(max_workers=args.parallel) as pool:
        runs = list(pool.map(lambda job: one_run(job[0], job[1], args), jobs))
    for r in runs:
        if "error" in r:
            print(f"{r['object']} seed {r['seed']}: {r['error']}", file=sys.stderr)
    print(
        f"`graspbo run --physics {args.physics} {args.extra}`".replace("  ", " ")
        + f", {args.seeds} seeds per object"
    )
    print()
    print(
        "| object | robust mean / noise-free (median) | force closure (median) | fragile | "
        "trials | wall |"
    )
    print("| --- | --- | --- | --- | --- | --- |")
    for o in objects:
        print(row(o, [r for r in runs if r["object"] == o]))
    if args.json is not None:
        args.json.write_text(json.dumps(runs, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
