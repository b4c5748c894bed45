"""``graspbo experiment truth|scan1d|table1|random|peers|robust|highdim|holding|all|report``.

Every experiment writes its data and figures under ``--out`` (default ``results/``) and
its wall time to ``<out>/timing.json``; every run ends by regenerating the report
(``docs/results.md`` for ``--out results``, else ``<out>/results.md``) from what is there.

``--hand`` and ``--objects`` run the ground truth and BO vs random with another hand or on
some of the objects (e.g. ``graspbo experiment truth --hand parallel --objects
sphere,cylinder,cuboid --out results/parallel``, then ``random`` with the same options); the
report of such a folder has those two sections only (:mod:`graspbo.experiments.report_hand`).
The other experiments run on the paper's hand and objects. ``--physics`` applies to every
experiment: ``dynamic`` (the default: the hand closes on a free object) or ``kinematic``
(OpenRAVE's grasper, the paper's set-up, kept as the control in ``results/kinematic``).
``--dims`` gives ``highdim`` a grasp space of one's own (any of the hand's parameters, e.g.
``graspbo experiment highdim --dims distance_m,offset_m,roll_rad --out results/3d``) in place
of its 4-D and 6-D spaces.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from graspbo_common.cli_types import int_in
from graspbo_common.mesh_cli import add_object_file_arguments, load_object_file

EXPERIMENTS = ("truth", "scan1d", "table1", "random", "peers", "robust", "highdim", "holding")
# What --hand and --objects apply to.
SCOPED = ("truth", "random")
DEFAULT_OUT = Path("results")


def register(sub: Any) -> None:
    p = sub.add_parser(
        "experiment",
        help="regenerate the paper's Section III experiments and docs/results.md",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("which", choices=[*EXPERIMENTS, "all", "report"])
    p.add_argument("--quick", action="store_true", help="tiny sizes: a smoke test (< 3 min)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="results folder (results/)")
    p.add_argument(
        "--seeds",
        type=int_in(1, 1000),
        default=None,
        metavar="N",
        help="seeds of every experiment (1 to 1000)",
    )
    p.add_argument(
        "--hand",
        default=None,
        help="truth and random with this hand (barrett | parallel; default barrett)",
    )
    p.add_argument(
        "--objects",
        default=None,
        metavar="A,B,...",
        help="truth and random on these objects (default: the paper's seven)",
    )
    p.add_argument(
        "--physics",
        default=None,
        help="every experiment with this grasper (dynamic | kinematic; default dynamic, the "
        "hand closing on a free object; kinematic: the paper's, the control: docs/physics.md)",
    )
    p.add_argument(
        "--dims",
        default=None,
        metavar="A,B,...",
        help="highdim in this grasp space instead of its 4-D and 6-D ones",
    )
    add_object_file_arguments(p.add_argument_group("truth and random on your own mesh"))
    p.add_argument(
        "--doc",
        type=Path,
        default=None,
        help="report path (default docs/results.md for --out results, else <out>/results.md)",
    )
    from graspbo_common.cli_types import add_log_level_argument

    add_log_level_argument(p, "WARNING")
    p.set_defaults(handler=_experiment)


def report_path(out: Path, doc: Path | None) -> Path:
    if doc is not None:
        return doc
    if out.resolve() == DEFAULT_OUT.resolve():
        return Path("docs") / "results.md"
    return out / "results.md"


def _runner(name: str) -> Callable[[Path, Any, str], Any]:
    if name == "truth":
        from graspbo.experiments.truth import run_truth

        return run_truth
    if name == "scan1d":
        from graspbo.experiments.scan1d import run_scan1d

        return run_scan1d
    if name == "table1":
        from graspbo.experiments.table1 import run_table1

        return run_table1
    if name == "random":
        from graspbo.experiments.bo_vs_random import run_bo_vs_random

        return run_bo_vs_random
    if name == "peers":
        from graspbo.experiments.peers import run_peers

        return run_peers
    if name == "highdim":
        from graspbo.experiments.highdim import run_highdim

        return run_highdim
    if name == "holding":
        from graspbo.experiments.holding import run_holding

        return run_holding
    from graspbo.experiments.robust import run_robust

    return run_robust


def cpu_seconds() -> float:
    """CPU time of this process and of every child it has waited for."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def provenance() -> dict[str, Any]:
    """The commit the code ran at and the optimiser/worker/common files that differed from it
    (the results depend on them; other people edit the same checkout)."""
    import subprocess

    def git(*args: str) -> str:
        try:
            done = subprocess.run(
                ["git", *args], capture_output=True, text=True, timeout=30, check=False
            )
        except OSError:
            return ""
        return done.stdout if done.returncode == 0 else ""

    dirty = git("status", "--porcelain", "--", "common", "services", "assets")
    return {
        "commit": git("rev-parse", "--short", "HEAD").strip() or None,
        # Porcelain lines are "XY path": two status letters and a space before the path.
        "modified": [line[3:] for line in dirty.splitlines() if line.strip()],
    }


def cpu_model() -> str | None:
    """The processor's model name (Linux), for the report to say where a time was taken."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def _record_time(
    out: Path, name: str, seconds: float, cpu: float, quick: bool, source: dict[str, Any]
) -> None:
    path = out / "timing.json"
    timing = json.loads(path.read_text()) if path.exists() else {}
    timing[name] = {
        "seconds": round(seconds, 1),
        "cpu_seconds": round(cpu, 1),
        # Other jobs on the machine stretch the wall time; the load says how much.
        "load_average_1min": round(os.getloadavg()[0], 2),
        "cpus": os.cpu_count(),
        "cpu_model": cpu_model(),
        "quick": quick,
        "finished": time.strftime("%Y-%m-%d %H:%M:%S"),
        **source,
    }
    path.write_text(json.dumps(timing, indent=2) + "\n")


def _experiment(args: argparse.Namespace) -> int:
    import logging

    from graspbo_common.errors import GraspboError

    logging.basicConfig(level=args.log_level, format="%(asctime)s %(name)s %(message)s")
    from graspbo.experiments.report import write_report
    from graspbo.experiments.settings import plan_for

    if args.seeds is not None and args.seeds < 1:
        raise GraspboError(f"--seeds must be >= 1, got {args.seeds}")
    scope = _scope(args)
    plan = plan_for(
        args.quick, args.seeds, *scope, meshes=_user_meshes(args), physics=_physics(args)
    )
    if plan.meshes:
        scope = (scope[0], tuple(mesh.name for mesh, _ in plan.meshes))
        plan = replace(plan, objects=scope[1])
    plan = _with_dims(args, plan)
    out: Path = args.out
    names = EXPERIMENTS if args.which == "all" else () if args.which == "report" else (args.which,)
    if not plan.paper_setup and any(n not in SCOPED for n in names):
        raise GraspboError(
            f"experiment {args.which} runs the paper's hand and objects: --hand, --objects "
            "and --object-file apply to "
            f"{' and '.join(SCOPED)} (run each of them, then `report`)"
        )
    out.mkdir(parents=True, exist_ok=True)
    started, cpu_started, source_at_start = time.perf_counter(), cpu_seconds(), provenance()
    for name in names:
        command = "graspbo experiment " + shlex.join(
            [name, *(["--quick"] if args.quick else []), "--out", str(out)]
            + ([f"--seeds={args.seeds}"] if args.seeds is not None else [])
            + ([f"--hand={args.hand}"] if args.hand is not None else [])
            + ([f"--objects={args.objects}"] if args.objects is not None else [])
            + ([f"--dims={args.dims}"] if args.dims is not None else [])
            # Always said: the command reproduces the results whatever the default becomes.
            + [f"--physics={plan.physics}"]
            + (shlex.split(plan.meshes[0][1]) if plan.meshes else [])
        )
        t, cpu, source = time.perf_counter(), cpu_seconds(), provenance()
        print(f"experiment {name} ...", file=sys.stderr, flush=True)
        _runner(name)(out, plan, command)
        seconds = time.perf_counter() - t
        _record_time(out, name, seconds, cpu_seconds() - cpu, args.quick, source)
        print(f"experiment {name}: {seconds:.0f} s", file=sys.stderr, flush=True)
    if args.which == "all":
        elapsed = time.perf_counter() - started
        _record_time(out, "all", elapsed, cpu_seconds() - cpu_started, args.quick, source_at_start)
    doc = report_path(out, args.doc)
    if plan.paper_setup:
        write_report(out, doc, plan)
    else:
        from graspbo.experiments.report_hand import write_hand_report

        write_hand_report(out, doc, plan)
    print(f"report {doc}", file=sys.stderr)
    return 0


def _with_dims(args: argparse.Namespace, plan: Any) -> Any:
    """``plan`` with ``--dims``'s space as highdim's only one (checked on every object it
    runs on: one-line errors)."""
    from graspbo_common.errors import GraspboError
    from graspbo_common.objects import grasp_space

    if args.dims is None:
        return plan
    if args.which != "highdim":
        raise GraspboError(
            f"--dims applies to highdim (the experiment in grasp spaces of one's choice), "
            f"not to {args.which}"
        )
    names = _names(args.dims, "--dims", "parameter")
    for obj in plan.highdim_objects:
        try:
            grasp_space(obj, list(names))
        except GraspboError as exc:
            raise GraspboError(f"--dims {args.dims}: {exc}") from None
    return replace(plan, highdim_spaces=((f"{len(names)}d", names),))


def _physics(args: argparse.Namespace) -> str:
    """``--physics``, checked (a one-line error naming the choices); for ``report`` without
    it, what the folder's ground truth was made with."""
    from graspbo_common.grasping import DEFAULT_PHYSICS, LEGACY_PHYSICS, check_physics

    if args.physics is not None:
        return check_physics(args.physics)
    path = args.out / "truth" / "truth.json"
    if args.which == "report" and path.exists():
        return str(json.loads(path.read_text()).get("physics", LEGACY_PHYSICS))
    return DEFAULT_PHYSICS


def _user_meshes(args: argparse.Namespace) -> tuple[tuple[Any, str], ...]:
    """``--object-file``'s mesh with the options that load it again, or nothing."""
    from graspbo_common.errors import GraspboError

    loaded = load_object_file(args)
    if loaded is None:
        return ()
    if args.objects is not None:
        raise GraspboError("--objects and --object-file name the objects twice: give one")
    flags = shlex.join(
        [
            f"--object-file={args.object_file}",
            f"--object-scale={args.object_scale:g}",
            f"--object-frame={args.object_frame}",
        ]
    )
    return ((loaded.mesh, flags),)


def _scope(args: argparse.Namespace) -> tuple[str, tuple[str, ...]]:
    """The hand and objects of ``--hand`` / ``--objects``, checked (one-line errors)."""
    from graspbo_common.hands import DEFAULT_HAND, get_hand
    from graspbo_common.objects import OBJECT_NAMES, OBJECTS, get_object

    if args.which == "report" and args.hand is None and args.objects is None:
        # The report of what is there: a folder's ground truth says what it was made with.
        path = args.out / "truth" / "truth.json"
        if path.exists():
            truth = json.loads(path.read_text())
            return truth.get("hand", DEFAULT_HAND), tuple(truth["objects"])
    hand = get_hand(args.hand or DEFAULT_HAND).name
    if args.objects is None:
        return hand, OBJECT_NAMES

    names = _names(args.objects, "--objects", "object")
    for name in names:
        get_object(name)
    # The catalogue's order (the paper's seven first), so that the same set is the same scope.
    order = list(OBJECTS)
    return hand, tuple(sorted(names, key=order.index))


def _names(value: str, flag: str, what: str) -> tuple[str, ...]:
    """The names of a comma list option, or a one-line error for none or one twice."""
    from graspbo_common.errors import GraspboError

    names = tuple(n.strip() for n in value.split(",") if n.strip())
    if not names or len(set(names)) != len(names):
        raise GraspboError(f"{flag} {value!r}: expected distinct {what} names separated by commas")
    return names
