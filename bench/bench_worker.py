"""Grasp worker benchmark: time of one evaluation per object, and a 101 x 101 scan.

    uv run python bench/bench_worker.py                 # evaluations + the mug scan
    uv run python bench/bench_worker.py --scan all      # + every object's scan
    uv run python bench/bench_worker.py --scan none --n 200 --repeats 5
    uv run python bench/bench_worker.py --scan none --user-meshes 20000   # + user meshes
    uv run python bench/bench_worker.py --hand parallel # the parallel-jaw gripper
    uv run python bench/bench_worker.py --scan none --user-meshes 20000 --queries
    uv run python bench/bench_worker.py --physics dynamic [--lift-test] --scan none

``--physics dynamic`` closes on a free object (docs/physics.md); the table then also gives the
evaluations that failed (the closing did not come to rest), those taken still creeping, and
the deepest hand-object overlap at rest. Goal there: <= 20 ms median per evaluation (<= 60 ms
with ``--lift-test``), <= 5 min per 101 x 101 scan.

Evaluations: ``--n`` grasps drawn uniformly (seeded; ``--points grid``: a ``--grid`` square
grid instead) from each object's 2-D space
(``distance_m``, ``offset_m``) for ``--hand`` (default barrett) in one process, after one
warm-up per object (first use loads the mesh), in ``--repeats`` rounds over all objects.
Prints the median over all rounds and the range of the per-round medians (the machine is
shared), p90 and the touching / no contact / backed-off start counts. Scan: ``graspbo scan``
wall time on ``--workers`` processes (default 2, the machine's cores). Goal: <= 5 ms median
per evaluation, <= 60 s per scan. The last line, a digest of every quality in the first round,
tells whether two versions of the code evaluate these grasps identically. ``--queries`` then
evaluates the same grasps once more, counting PyBullet's closest-point queries per object by
what they ask (the object's mesh, its convex hull, its bounding polytope, or anything else:
the hand itself, the probes): where an evaluation's engine time goes.
"""

from __future__ import annotations

import argparse
import hashlib
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np


def user_meshes(faces: int, folder: Path) -> dict[str, Any]:
    """Two generated user meshes of about ``faces`` triangles, loaded as `--object-file`
    loads them: a convex ellipsoid (60 x 48 x 84 mm) and a concave ring stood on its edge
    (84 mm across, 24 mm thick, its hole facing the hand)."""
    import trimesh
    from graspbo_common.mesh_object import load_mesh_file

    level = max(1, round(np.log(faces / 20) / np.log(4)))  # an icosphere has 20 * 4^k faces
    ellipsoid = trimesh.creation.icosphere(subdivisions=level, radius=0.03)
    ellipsoid.apply_scale([1.0, 0.8, 1.4])
    sections = max(8, round(np.sqrt(faces / 8)))  # a torus has 2 * major * minor faces
    ring = trimesh.creation.torus(0.03, 0.012, major_sections=4 * sections, minor_sections=sections)
    ring.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1.0, 0.0, 0.0]))
    meshes = {}
    for label, mesh in (("ellipsoid", ellipsoid), ("ring", ring)):
        path = folder / f"{label}.stl"
        mesh.export(path)
        loaded = load_mesh_file(path)
        meshes[f"{label} ({len(loaded.mesh.faces)} f)"] = loaded.mesh
    return meshes


def bench_evaluations(
    n: int,
    seed: int,
    repeats: int,
    objects: dict[str, Any],
    hand: str,
    physics: str = "kinematic",
    lift_test: bool = False,
    grid: int | None = None,
) -> None:
    from graspbo_common.objects import grasp_space
    from graspbo_worker.simulator import EvaluationError, GraspSimulator

    rng = np.random.default_rng(seed)
    sim = GraspSimulator()
    points = {}
    if grid is not None:
        axis = np.linspace(0.0, 1.0, grid)
        units = np.array([[u, v] for u in axis for v in axis])
        n = len(units)
    for name, obj in objects.items():
        space = grasp_space(obj, 2, hand=hand)
        drawn = units if grid is not None else rng.random((n, space.dim))
        points[name] = [space.from_unit(u) for u in drawn]
        sim.evaluate(obj, points[name][0], hand=hand)  # warm-up: mesh and hand load
    options: dict[str, Any] = {"hand": hand, "physics": physics, "lift_test": lift_test}
    # Round k times the same grasps on every object in turn: a burst of load on this shared
    # machine then hits every object alike, and the median over rounds discards it.
    times: dict[str, list[float]] = {name: [] for name in objects}
    kinds: dict[str, list[int]] = {name: [0, 0, 0] for name in objects}
    dynamic: dict[str, list[float]] = {name: [0, 0, 0.0, 0] for name in objects}
    digest = hashlib.sha256()
    for round_ in range(repeats):
        for name, obj in objects.items():
            for params in points[name]:
                start = time.perf_counter()
                try:
                    outcome = sim.evaluate(obj, params, **options)
                except EvaluationError:
                    times[name].append(time.perf_counter() - start)
                    if round_ == 0:
                        dynamic[name][0] += 1
                        digest.update(struct.pack("<d", float("nan")))
                    continue
                times[name].append(time.perf_counter() - start)
                if round_ == 0:
                    kinds[name][2 if outcome.collision else (0 if outcome.n_contacts else 1)] += 1
                    digest.update(struct.pack("<d", outcome.quality))
                    if physics == "dynamic":
                        dynamic[name][1] += outcome.at_rest is False
                        dynamic[name][2] = max(dynamic[name][2], outcome.penetration_m)
                        dynamic[name][3] += bool(outcome.held)
    grasps = f"a {grid} x {grid} grid of" if grid is not None else f"{n} uniform (seed {seed})"
    print(
        f"one evaluation, {hand} hand, {physics} physics{' + lift test' if lift_test else ''}, "
        f"{grasps} 2-D grasps per object, {repeats} rounds, CPU: {_cpu()}"
    )
    extra = "  failed/creeping/max overlap mm/held" if physics == "dynamic" else ""
    print(
        f"{'object':22s} {'median ms':>9s} {'rounds':>17s} {'p90 ms':>8s} {'max ms':>8s}"
        "  touch/none/backed off" + extra
    )
    medians = []
    for name in objects:
        t = np.array(times[name]) * 1e3
        per_round = [float(np.median(r)) for r in t.reshape(repeats, n)]
        medians.append(np.median(t))
        spread = f"{min(per_round):.2f}..{max(per_round):.2f}"
        failed, creeping, overlap, held = dynamic[name]
        tail = (
            f"  {failed:.0f}/{creeping:.0f}/{overlap * 1e3:.2f}/{held:.0f}"
            if physics == "dynamic"
            else ""
        )
        print(
            f"{name:22s} {np.median(t):9.2f} {spread:>17s} {np.percentile(t, 90):8.2f} "
            f"{t.max():8.2f}  {kinds[name][0]}/{kinds[name][1]}/{kinds[name][2]}" + tail
        )
    print(f"{'all objects':22s} {np.median(medians):9.2f} (median of the medians)")
    # Two trees that give the same digest evaluated every grasp to the same bits: a speed-up
    # that changes no outcome.
    print(f"qualities sha256: {digest.hexdigest()[:16]}")
    sim.close()


def _counting(query: Any, kinds: dict[int | None, str], tally: dict[str, list[float]]) -> Any:
    """``query`` (pybullet.getClosestPoints) that adds each call's count, time and points to
    ``tally`` under the kind of body it asks about."""

    def counted(a: int, b: int, radius: float, **options: Any) -> Any:
        start = time.perf_counter()
        found = query(a, b, radius, **options)
        row = tally.setdefault(kinds.get(b, "other"), [0, 0.0, 0])
        row[0] += 1
        row[1] += time.perf_counter() - start
        row[2] += len(found)
        return found

    return counted


def bench_queries(n: int, seed: int, objects: dict[str, Any], hand: str) -> None:
    import pybullet
    from graspbo_common.objects import grasp_space
    from graspbo_worker.simulator import GraspSimulator

    rng = np.random.default_rng(seed)
    sim = GraspSimulator()
    query = pybullet.getClosestPoints
    print(f"closest-point queries per evaluation, {hand} hand, the same grasps once more")
    print(f"{'object':22s} {'asks':6s} {'queries':>8s} {'ms':>7s} {'us/query':>9s} {'points':>7s}")
    try:
        for name, obj in objects.items():
            space = grasp_space(obj, 2, hand=hand)
            points = [space.from_unit(u) for u in rng.random((n, space.dim))]
            sim.evaluate(obj, points[0], hand=hand)
            # The bench reads the world's bodies: which query asks what is not an outcome.
            model = sim._ensure_world().object(obj)
            kinds: dict[int | None, str] = {
                model.body: "mesh",
                model.hull_body: "hull",
                model.bound_body: "bound",
            }
            tally: dict[str, list[float]] = {}
            pybullet.getClosestPoints = _counting(query, kinds, tally)
            for params in points:
                sim.evaluate(obj, params, hand=hand)
            pybullet.getClosestPoints = query
            for kind in ("mesh", "hull", "bound", "other"):
                if kind in tally:
                    calls, seconds, found = tally[kind]
                    print(
                        f"{name:22s} {kind:6s} {calls / n:8.1f} {seconds / n * 1e3:7.3f} "
                        f"{seconds / calls * 1e6:9.1f} {found / calls:7.1f}"
                    )
    finally:
        pybullet.getClosestPoints = query
        sim.close()


def _cpu() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return "unknown"


def bench_scan(
    objects: list[str], workers: int, grid: int, hand: str, physics: str = "kinematic"
) -> None:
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
                    "--physics",
                    physics,
                ],
                check=True,
                stderr=subprocess.DEVNULL,
            )
            wall = time.perf_counter() - start
        print(
            f"scan {name:15s} {grid}x{grid} ({hand}, {physics}) on {workers} processes: "
            f"{wall:6.1f} s wall"
        )


def main() -> int:
    from graspbo_common.objects import OBJECT_NAMES

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=300, help="evaluations per object")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scan", default="mug", help="object, 'all' or 'none'")
    parser.add_argument("--grid", type=int, default=101)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3, help="rounds over all objects")
    parser.add_argument(
        "--user-meshes",
        type=int,
        default=0,
        metavar="FACES",
        help="also two generated user meshes of about FACES triangles (e.g. 20000)",
    )
    parser.add_argument("--hand", default="barrett", help="barrett | parallel")
    parser.add_argument(
        "--queries", action="store_true", help="then count the engine's queries per object"
    )
    parser.add_argument("--physics", default="kinematic", help="kinematic | dynamic")
    parser.add_argument("--lift-test", action="store_true", help="dynamic: lift and shake")
    parser.add_argument(
        "--points",
        choices=("uniform", "grid"),
        default="uniform",
        help="the grasps: --n uniform ones, or a --grid x --grid grid (both 2-D)",
    )
    args = parser.parse_args()
    objects: dict[str, Any] = {name: name for name in OBJECT_NAMES}
    with tempfile.TemporaryDirectory() as tmp:
        if args.user_meshes:
            objects.update(user_meshes(args.user_meshes, Path(tmp)))
        bench_evaluations(
            args.n, args.seed, args.repeats, objects, args.hand, args.physics, args.lift_test,
            args.grid if args.points == "grid" else None,
        )  # fmt: skip
        if args.queries:
            bench_queries(args.n, args.seed, objects, args.hand)
    if args.scan != "none":
        objects = list(OBJECT_NAMES) if args.scan == "all" else [args.scan]
        bench_scan(objects, args.workers, args.grid, args.hand, args.physics)
    return 0


if __name__ == "__main__":
    sys.exit(main())
