"""Time `grasp_quality` on random contact sets of 1, 2, 3, 6 and 12 contacts.

Contacts lie on a sphere of radius rho = 5 cm with inward normals tilted up to ~25 degrees,
mu = 0.5 and 8 cone edges, as the worker evaluates them. Prints, per contact count, the
median and p90 time of all sets and of the force-closure ones (those need the Ferrari-Canny
epsilon, the others only the min-norm point).

    uv run python bench/bench_quality.py [--sets 200] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from graspbo_worker.quality import grasp_quality

RHO_M = 0.05
CONTACT_COUNTS = (1, 2, 3, 6, 12)


def contact_sets(
    k: int, n_sets: int, rng: np.random.Generator
) -> list[tuple[np.ndarray, np.ndarray]]:
    sets = []
    for _ in range(n_sets):
        direction = rng.normal(size=(k, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        normals = -direction + 0.25 * rng.normal(size=(k, 3))
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        sets.append((direction * RHO_M, normals))
    return sets


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sets", type=int, default=200, help="contact sets per count")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    grasp_quality(*contact_sets(6, 1, rng)[0], rho=RHO_M)  # imports and first-call costs

    print(f"grasp_quality, mu = 0.5, 8 cone edges, {args.sets} sets per row, times in ms")
    print(
        f"{'contacts':>8} {'median':>8} {'p90':>8} {'FC share':>9} {'FC median':>10} {'FC p90':>8}"
    )
    for k in CONTACT_COUNTS:
        seconds, closure = [], []
        for points, normals in contact_sets(k, args.sets, rng):
            start = time.perf_counter()
            q = grasp_quality(points, normals, rho=RHO_M)
            seconds.append(time.perf_counter() - start)
            closure.append(q.force_closure)
        ms = np.array(seconds) * 1e3
        fc = ms[np.array(closure)]
        fc_median = f"{np.median(fc):10.3f}" if fc.size else f"{'-':>10}"
        fc_p90 = f"{np.percentile(fc, 90):8.3f}" if fc.size else f"{'-':>8}"
        print(
            f"{k:8d} {np.median(ms):8.3f} {np.percentile(ms, 90):8.3f} "
            f"{fc.size / ms.size:9.0%} {fc_median} {fc_p90}"
        )


if __name__ == "__main__":
    main()
