"""``graspbo objects | evaluate | scan | assets``: the grasp worker's commands."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from graspbo_common.cli_types import (
    SEED,
    add_log_level_argument,
    add_noise_arguments,
    int_at_least,
    int_in,
    worker_count,
)
from graspbo_common.mesh_cli import add_object_file_arguments, load_object_file
from graspbo_common.mesh_object import MeshObject
from graspbo_common.protocol import MAX_EXECUTIONS
from graspbo_common.space import ParameterError
from graspbo_common.writable import check_writable_file


def register(sub: Any) -> None:
    objects = sub.add_parser("objects", help="list the objects, their sizes and grasp spaces")
    objects.add_argument(
        "--hand", default=None, help="the grasp spaces for this hand (default barrett)"
    )
    objects.add_argument("--json", action="store_true", help="print JSON")
    add_object_file_arguments(objects)
    objects.set_defaults(handler=_objects)
    _register_evaluate(sub)
    _register_scan(sub)
    assets = sub.add_parser("assets", help="regenerate the hand URDF and the object meshes")
    assets.add_argument("--out", type=Path, default=None, help="assets directory")
    assets.set_defaults(handler=_assets)


EXECUTIONS = int_in(1, MAX_EXECUTIONS)


def _register_evaluate(sub: Any) -> None:
    evaluate = sub.add_parser("evaluate", help="simulate one grasp trial")
    evaluate.add_argument("--object", default=None, help="object name (see `graspbo objects`)")
    add_object_file_arguments(evaluate)
    evaluate.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a grasp parameter, e.g. distance_m=0.02 (repeatable; others default to 0)",
    )
    add_noise_arguments(evaluate)
    evaluate.add_argument(
        "--seed",
        type=SEED,
        default=None,
        help="seed of the pose and output noise (default: fresh each time; with --robust: 0)",
    )
    evaluate.add_argument(
        "--robust",
        type=EXECUTIONS,
        default=None,
        metavar="N",
        help="also the grasp's quality over N executions with the pose noise (mean, 10th "
        "percentile; the same N pose errors for every grasp with one --seed; N at most "
        f"{MAX_EXECUTIONS})",
    )
    _grasping_arguments(evaluate)
    evaluate.add_argument("--assets", type=Path, default=None, help="assets directory")
    evaluate.add_argument("--full", action="store_true", help="include contacts and link poses")
    evaluate.add_argument("--json", action="store_true", help="print JSON")
    evaluate.set_defaults(handler=_evaluate)


def _register_scan(sub: Any) -> None:
    scan = sub.add_parser("scan", help="dense grid of grasp qualities and a heat map")
    scan.add_argument("--object", default=None, help="object name (see `graspbo objects`)")
    add_object_file_arguments(scan)
    scan.add_argument("--grid", type=int_at_least(2), default=101, help="points per axis")
    scan.add_argument(
        "--dims",
        type=int,
        choices=(1, 2),
        default=2,
        help="1: distance only; 2: distance and offset (default)",
    )
    scan.add_argument("--out", type=Path, required=True, help="output .npz")
    scan.add_argument("--png", type=Path, default=None, help="heat map (2-D) or curve (1-D)")
    scan.add_argument("--quiet", action="store_true", help="no progress line (rate, ETA)")
    add_log_level_argument(scan, "WARNING")
    scan.add_argument(
        "--workers",
        type=worker_count,
        default=None,
        help="processes (default: all cores; at most 4 per core)",
    )
    scan.add_argument(
        "--assets", type=Path, default=None, help="assets directory (default: the package's)"
    )
    scan.add_argument(
        "--robust",
        type=EXECUTIONS,
        default=None,
        metavar="N",
        help="also the robust quality at every point: N executions with the pose noise",
    )
    add_noise_arguments(scan, output=False)
    scan.add_argument("--seed", type=SEED, default=0, help="robust: pose-error seed")
    _grasping_arguments(scan)
    scan.set_defaults(handler=_scan)


def _grasping_arguments(p: argparse.ArgumentParser) -> None:
    from graspbo_common.grasping import add_grasping_arguments

    add_grasping_arguments(p)


def _grasped(args: argparse.Namespace) -> str | MeshObject:
    """What a command grasps: ``--object NAME`` or the mesh of ``--object-file`` (checked)."""
    from graspbo_common.objects import get_object

    loaded = load_object_file(args)
    if loaded is not None:
        if args.object is not None:
            raise ParameterError("--object and --object-file name two objects: give one")
        return loaded.mesh  # type: ignore[no-any-return]
    if args.object is None:
        raise ParameterError("name the object: --object NAME (see `graspbo objects`) or "
                             "--object-file PATH")  # fmt: skip
    get_object(args.object)
    return str(args.object)


def _objects(args: argparse.Namespace) -> int:
    from graspbo_common.hands import DEFAULT_HAND, get_hand
    from graspbo_common.objects import OBJECTS, describe, grasp_space

    hand = get_hand(args.hand or DEFAULT_HAND)
    loaded = load_object_file(args)
    described = [(OBJECTS[n], describe(OBJECTS[n])) for n in OBJECTS]
    if loaded is not None:
        described = [(loaded.mesh, loaded.describe())]
    rows = []
    for obj, row in described:
        row["grasp_space"] = {
            "1d": grasp_space(obj, 1, hand=hand.name).to_dict(),
            "2d": grasp_space(obj, 2, hand=hand.name).to_dict(),
            # Every parameter the hand has.
            "all": grasp_space(obj, list(hand.parameters), hand=hand.name).to_dict(),
        }
        rows.append(row)
    if args.json:
        summary = {
            "name": hand.name,
            "description": hand.description,
            "reach_m": hand.reach_m,
            "half_width_m": hand.half_width_m,
            "parameters": list(hand.parameters),
            "closures": list(hand.closures),
        }
        print(json.dumps({"hand": summary, "objects": rows}, indent=2))
        return 0
    print(f"hand: {hand.name} ({hand.description})")
    for row in rows:
        size = " x ".join(f"{1000 * s:.0f}" for s in row["size_m"])
        bounds = ", ".join(
            f"{p['name']} [{p['low']:g}, {p['high']:g}]"
            for p in row["grasp_space"]["2d"]["parameters"]
        )
        print(f"{row['name']:15s} {row['kind']:11s} {size:>16s} mm   {bounds}")
    return 0


def parse_sets(items: list[str], command: str = "evaluate") -> dict[str, float]:
    """``--set NAME=VALUE`` options as parameters (each once, each a number)."""
    params: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ParameterError(f"--set {item!r}: expected NAME=VALUE, e.g. distance_m=0.02")
        if name.strip() in params:
            raise ParameterError(f"--set {name.strip()} is given twice: give each parameter once")
        try:
            params[name.strip()] = float(value)
        except ValueError:
            raise ParameterError(f"--set {item!r}: {value!r} is not a number") from None
    if not params:
        raise ParameterError(f"{command} needs at least one --set NAME=VALUE, e.g. distance_m=0.02")
    return params


def _evaluate(args: argparse.Namespace) -> int:
    from graspbo_common.grasping import (
        check_closure,
        check_dynamic_options,
        check_procedure,
        check_touch,
    )
    from graspbo_common.objects import validate_grasp

    from graspbo_worker.pose import PoseNoise
    from graspbo_worker.simulator import GraspSimulator

    obj = _grasped(args)
    check_closure(args.closure, args.hand)
    check_procedure(args.procedure)
    check_touch(args.touch_tolerance_m)
    check_dynamic_options(args)
    params = parse_sets(args.set)
    validate_grasp(obj, params, args.hand)  # before the engine loads
    noise = PoseNoise(args.noise_position_m, args.noise_rotation_rad, args.noise_output)
    if args.robust is not None and not (args.noise_position_m > 0 or args.noise_rotation_rad > 0):
        raise ParameterError(
            "--robust needs pose noise to execute the grasp with: --noise-position-m S "
            "and/or --noise-rotation-rad S"
        )
    grasping = _grasping(args)
    with GraspSimulator(args.assets) as sim:
        outcome = sim.evaluate(obj, params, noise=noise, seed=args.seed, **grasping)
        robust = (
            None
            if args.robust is None
            else sim.robust_quality(
                obj, params, noise, args.robust, seed=args.seed or 0, **grasping
            )
        )
    summary = _evaluation_summary(outcome.to_dict())
    if robust is not None:
        summary["robust"] = robust.to_dict()
    if args.full:
        summary["outcome"] = outcome.to_dict()
    if args.json:
        print(json.dumps(summary))
    else:
        for key, value in summary.items():
            print(f"{key}: {value}")
    return 0


def _grasping(args: argparse.Namespace) -> dict[str, Any]:
    """How the command's grasps are closed: the simulator's keyword arguments."""
    return {
        "closure": args.closure,
        "procedure": args.procedure,
        "touch_m": args.touch_tolerance_m,
        "hand": args.hand,
        "physics": args.physics,
        "lift_test": args.lift_test,
        "mass_kg": args.object_mass_kg,
    }


SUMMARY_FIELDS = (
    "object",
    "hand",
    "params",
    "quality",
    "quality_noise_free",
    "force_closure",
    "collision",
    "backoff_m",
    "closure",
    "procedure",
    "finger_stops",
)


def _evaluation_summary(data: dict[str, Any]) -> dict[str, Any]:
    """What ``graspbo evaluate`` prints of an outcome (``--full`` adds the whole of it)."""
    return {
        **{k: data[k] for k in SUMMARY_FIELDS},
        "contacts": data["n_contacts"],
        "contact_links": [c["link"] for c in data["contacts"]],
        "epsilon": data["epsilon"],
        "distance": data["distance"],
        "gap_m": data["gap_m"],
        "physics": data["physics"],
        **({k: data[k] for k in DYNAMIC_FIELDS} if data["physics"] == "dynamic" else {}),
        "seconds": data["seconds"],
    }


DYNAMIC_FIELDS = (
    "object_displacement_m",
    "object_rotation_rad",
    "object_mass_kg",
    "penetration_m",
    "simulated_s",
    "at_rest",
    "lift",
)


# 2048 x 2048 grasps: hours of simulation on one machine, and arrays of a few hundred MB.
MAX_SCAN_POINTS = 2048**2
# The grid's coordinates and every per-point result (quality, flags, the robust columns)
# are float64 arrays of its size: about this many per point.
SCAN_BYTES_PER_POINT = 8 * 12


def _check_scan_size(grid: int, dims: int) -> None:
    """Refuse a grid before NumPy is asked for its arrays (``--grid 100000`` in 2-D would be
    10^10 grasps and 74.5 GiB for the coordinates alone)."""
    points = grid**dims
    if points > MAX_SCAN_POINTS:
        largest = math.isqrt(MAX_SCAN_POINTS) if dims == 2 else MAX_SCAN_POINTS
        raise ParameterError(
            f"--grid {grid} in {dims}-D is {points:,} grasps (about "
            f"{points * SCAN_BYTES_PER_POINT / 2**30:,.1f} GiB of arrays): expected at most "
            f"{MAX_SCAN_POINTS:,} (--grid {largest} in {dims}-D)"
        )


def _robust_settings(args: argparse.Namespace) -> Any:
    """``--robust N``'s settings (None without it); it needs pose noise."""
    from graspbo_worker.scan import RobustSettings

    if args.robust is None:
        return None
    if not (args.noise_position_m > 0 or args.noise_rotation_rad > 0):
        raise ParameterError(
            "--robust needs pose noise to execute the grasps with: --noise-position-m S "
            "and/or --noise-rotation-rad S"
        )
    return RobustSettings(args.robust, args.noise_position_m, args.noise_rotation_rad, args.seed)


def _scan(args: argparse.Namespace) -> int:
    import logging

    logging.basicConfig(level=args.log_level, format="%(asctime)s %(name)s %(message)s")
    from graspbo_common.grasping import (
        check_closure,
        check_dynamic_options,
        check_procedure,
        check_touch,
    )

    from graspbo_worker.scan import plot_scan, scan

    obj = _grasped(args)
    check_closure(args.closure, args.hand)
    check_procedure(args.procedure)
    check_touch(args.touch_tolerance_m)
    check_dynamic_options(args)
    if args.grid < 2:
        raise ParameterError(f"--grid {args.grid}: expected at least 2 points per axis")
    _check_scan_size(args.grid, args.dims)
    # NumPy adds .npz to any other name: check and report the file that is written.
    out = args.out if args.out.suffix == ".npz" else args.out.with_name(args.out.name + ".npz")
    check_writable_file(out, "--out")
    if args.png is not None:
        check_writable_file(args.png, "--png")
    robust = _robust_settings(args)
    from graspbo_common.progress import ProgressMeter

    meter = ProgressMeter(args.grid**args.dims, "scan", unit="grasps", quiet=args.quiet)
    result = scan(
        obj,
        args.grid,
        args.dims,
        args.workers,
        args.assets,
        closure=args.closure,
        procedure=args.procedure,
        touch_m=args.touch_tolerance_m,
        robust=robust,
        hand=args.hand,
        physics=args.physics,
        lift_test=args.lift_test,
        progress=meter.update,
    )
    meter.close()
    result.save(out)
    if args.png is not None:
        plot_scan(result, args.png)
    print(
        f"{result.object_name} ({args.hand}): {result.quality.size} grasps in "
        f"{result.seconds:.1f} s on "
        f"{result.workers} processes, force closure {int(result.force_closure.sum())}, "
        f"collision {int(result.collision.sum())}, best {result.quality.max():.4f} -> {out}",
        file=sys.stderr,
    )
    return 0


def _assets(args: argparse.Namespace) -> int:
    from graspbo_worker.assets_build import build_all, default_assets_dir

    out = args.out or default_assets_dir()
    manifest = build_all(out)
    for name, entry in manifest["objects"].items():
        print(f"{name:15s} {entry['faces']:6d} faces  rho {entry['rho_m']:.4f} m  {entry['mesh']}")
    for name, urdf in manifest["hands"].items():
        print(f"hand {name:10s} -> {out}/{urdf}")
    return 0
