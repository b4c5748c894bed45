"""``graspbo experiment truth|scan1d|table1|random|peers|robust|highdim|all|report``.

Every experiment writes its data and figures under ``--out`` (default ``results/``) and
its wall time to ``<out>/timing.json``; every run ends by regenerating the report
(``docs/results.md`` for ``--out results``, else ``<out>/results.md``) from what is there.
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
from pathlib import Path
from typing import Any

EXPERIMENTS = ("truth", "scan1d", "table1", "random", "peers", "robust", "highdim")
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
    p.add_argument("--seeds", type=int, default=None, metavar="N", help="seeds of every experiment")
    p.add_argument(
        "--doc",
        type=Path,
        default=None,
        help="report path (default docs/results.md for --out results, else <out>/results.md)",
    )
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
    from graspbo_common.errors import GraspboError

    from graspbo.experiments.report import write_report
    from graspbo.experiments.settings import plan_for

    if args.seeds is not None and args.seeds < 1:
        raise GraspboError(f"--seeds must be >= 1, got {args.seeds}")
    plan = plan_for(args.quick, args.seeds)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    names = EXPERIMENTS if args.which == "all" else () if args.which == "report" else (args.which,)
    started, cpu_started, source_at_start = time.perf_counter(), cpu_seconds(), provenance()
    for name in names:
        command = "graspbo experiment " + shlex.join(
            [name, *(["--quick"] if args.quick else []), "--out", str(out)]
            + ([f"--seeds={args.seeds}"] if args.seeds is not None else [])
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
    write_report(out, doc, plan)
    print(f"report {doc}", file=sys.stderr)
    return 0
