"""``graspbo run | router | optimizer | worker``: starting the distributed trial service.

``graspbo run`` is the one-command form: in this process an embedded Zenoh router (loopback,
multicast scouting off) and the optimiser, plus N worker processes started with
``subprocess`` (never ``fork``: a forked Zenoh session hangs). Workers die with it (the kernel
signals them when their parent dies), and on completion, error or Ctrl-C it ends every
process it started. ``runs/<run-id>/processes.json`` lists them with their PIDs (the
recording's writer too, added when it starts with the first worker).

For several machines the same pieces run as separate long-lived services:
``graspbo router --listen tcp/0.0.0.0:7447``, ``graspbo worker --connect tcp/HOST:7447`` on
each worker host, and ``graspbo optimizer --connect tcp/HOST:7447 ...`` for each run.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import logging
import math
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path
from typing import Any

from graspbo_common.cli_types import (
    ATTEMPTS,
    TIMEOUT_S,
    TRIALS,
    add_noise_arguments,
    int_in,
    port,
    worker_count,
)
from graspbo_common.errors import GraspboError
from graspbo_common.grasping import (
    add_grasping_arguments,
    check_closure,
    check_dynamic_options,
    check_procedure,
    check_touch,
)
from graspbo_common.keys import valid_id
from graspbo_common.mesh_cli import add_object_file_arguments, load_object_file
from graspbo_common.protocol import MAX_EXECUTIONS
from graspbo_common.writable import check_writable_dir

from graspbo.resuming import DEFINING, OPERATIONAL, ResumePlan, plan_resume, with_defaults

log = logging.getLogger("graspbo.run")

DEFAULT_MAX_TRIALS = 60
MAX_RUN_ID = 64


DEFAULT_RUNS = Path("runs")


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _objective_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("objective")
    g.add_argument(
        "--objective",
        default="grasp",
        help="grasp (the simulator, default), a synthetic name, or package.module:function",
    )
    g.add_argument("--object", default="mug", help="object to grasp (see `graspbo objects`)")
    add_object_file_arguments(g)
    g.add_argument(
        "--dims", default="2", help="grasp parameters: 1, 2 or a comma list of names (default 2)"
    )
    g.add_argument(
        "--space",
        default=None,
        metavar="FILE.toml",
        help="parameter space of a synthetic or user objective: read here (a regular file of "
        "at most 1 MiB) and sent to the workers in every request",
    )
    add_noise_arguments(g)
    add_grasping_arguments(g)


def _config_argument(g: Any) -> None:
    g.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE.toml",
        help="options from a file (option = value, as runs/<id>/config.toml holds them); "
        "the command line overrides it",
    )


def _run_arguments(p: argparse.ArgumentParser) -> None:
    from graspbo_optimizer.cli import add_bo_arguments

    _objective_arguments(p)
    add_bo_arguments(p)
    g = p.add_argument_group("run")
    _config_argument(g)
    g.add_argument(
        "--max-trials",
        type=TRIALS,
        default=None,
        help=f"trial budget (default {DEFAULT_MAX_TRIALS}, at most 10^6; with --resume: the run's "
        "own; --trials is the same option)",
    )
    # The other name users reach for (`graspbo optimize` calls it --trials); separate, so that
    # an error names the flag that was typed.
    g.add_argument("--trials", dest="max_trials", type=TRIALS, default=None, help=argparse.SUPPRESS)
    g.add_argument("--out", type=Path, default=None, help="runs folder (default runs/)")
    g.add_argument("--run-id", default=None, help="default: date-time-object-seed-random")
    g.add_argument(
        "--trial-timeout",
        type=TIMEOUT_S,
        default=60.0,
        metavar="S",
        help=TIMEOUT_S.help("seconds per attempt (default 60)"),
    )
    g.add_argument(
        "--max-attempts",
        type=ATTEMPTS,
        default=3,
        help="attempts before a trial fails (default 3, at most 100)",
    )
    g.add_argument(
        "--wait-for-workers",
        type=TIMEOUT_S,
        default=120.0,
        metavar="S",
        help=TIMEOUT_S.help("how long to wait for the first worker (default 120)"),
    )
    g.add_argument(
        "--report-executions",
        type=int_in(0, MAX_EXECUTIONS),
        default=None,
        metavar="N",
        help="when the run stops, execute the chosen grasp N times under the run's pose noise "
        f"(else 2 mm / 0.02 rad) and report its robustness (default 32; 0 skips; at most "
        f"{MAX_EXECUTIONS})",
    )
    g.add_argument(
        "--no-journal-fsync",
        action="store_true",
        help="flush the journal but do not fsync it (faster, not crash-safe)",
    )
    g.add_argument("--quiet", action="store_true", help="no progress line")
    g.add_argument("--json", action="store_true", help="print the summary as JSON")
    _recording_arguments(p)
    # "Not given" must be told from a default by --resume (graspbo.resuming).
    p.set_defaults(**{dest: None for dest in [*DEFINING, *OPERATIONAL]})


def _recording_arguments(p: argparse.ArgumentParser) -> None:
    r = p.add_argument_group("recording (runs/<run-id>/recording.rrd, see docs/recording.md)")
    r.add_argument("--no-record", action="store_true", help="write no Rerun recording")
    r.add_argument(
        "--record-every",
        type=TRIALS,
        default=1,
        metavar="K",
        help="draw the GP model maps every K trials (default 1)",
    )
    r.add_argument(
        "--record-slice",
        default=None,
        metavar="NAME,NAME",
        help="with more than two parameters the maps are a 2-D slice through the incumbent: "
        "the two parameters that span it (default: the first two)",
    )
    r.add_argument(
        "--rerun-connect",
        default=None,
        metavar="URL",
        help="also stream live to a Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy",
    )


class ProcessList:
    """``runs/<run-id>/processes.json``: every process this launch started, with its PID,
    written anew whenever one is added (the recording's writer comes later, from a thread)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._entries: list[dict[str, Any]] = []
        self._path: Path | None = None

    def write_to(self, path: Path) -> None:
        with self._lock:
            self._path = path
            self._write()

    def add(self, **entry: Any) -> None:
        with self._lock:
            self._entries.append(entry)
            self._write()

    def _write(self) -> None:
        from graspbo_common.writable import write_atomically

        if self._path is not None:
            # Whole or not at all: a half-written list would hide the processes to stop.
            failure = write_atomically(
                self._path, (json.dumps(self._entries, indent=2) + "\n").encode()
            )
            if failure is not None:  # a full disk: the journal's own failure stops the run
                log.warning("could not write %s: %s", self._path, failure)


def _recorders(
    args: argparse.Namespace, run_dir: Path, processes: ProcessList | None = None
) -> list[Any]:
    """The run's observers: the Rerun recording unless --no-record."""
    if args.no_record:
        if args.rerun_connect:
            raise GraspboError("--rerun-connect streams the recording: drop --no-record or it")
        return []
    from graspbo_optimizer.recording import RerunRecorder

    def writer_started(pid: int) -> None:
        assert processes is not None
        processes.add(role="recording-writer", pid=pid)

    return [
        RerunRecorder(
            run_dir,
            model_every=args.record_every,
            connect_url=args.rerun_connect,
            on_writer_started=None if processes is None else writer_started,
            slice_names=args.record_slice,
        )
    ]


def register(sub: Any) -> None:
    from graspbo_common.cli_types import add_log_level_argument
    from graspbo_common.zenoh_config import add_zenoh_config_argument

    run = sub.add_parser(
        "run",
        help="run an optimisation: embedded router, optimiser and N local workers",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _run_arguments(run)
    run.add_argument(
        "--workers",
        type=worker_count,
        default=2,
        help="worker processes (default 2; at most 4 per core)",
    )
    run.add_argument("--port", type=port, default=0, help="router port on 127.0.0.1 (0: any free)")
    run.add_argument(
        "--resume",
        type=Path,
        default=None,
        metavar="RUN_DIR",
        help="continue runs/<run-id> from its journal",
    )
    add_log_level_argument(run, "WARNING")
    run.set_defaults(handler=cmd_run)

    opt = sub.add_parser("optimizer", help="run an optimisation against a running router")
    _run_arguments(opt)
    opt.add_argument(
        "--connect",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help="the router to reach (default tcp/127.0.0.1:7447; repeatable)",
    )
    opt.add_argument(
        "--resume",
        type=Path,
        default=None,
        metavar="RUN_DIR",
        help="continue runs/<run-id> from its journal",
    )
    add_zenoh_config_argument(opt)
    add_log_level_argument(opt, "INFO")
    opt.set_defaults(handler=cmd_optimizer)
    _register_router_and_worker(sub)


def _register_router_and_worker(sub: Any) -> None:
    from graspbo_common.cli_types import add_log_level_argument
    from graspbo_common.zenoh_config import add_zenoh_config_argument
    from graspbo_worker.service import add_arguments as add_worker_arguments

    router = sub.add_parser("router", help="a Zenoh router for optimiser and workers")
    router.add_argument(
        "--listen",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help="default tcp/127.0.0.1:7447 (or the file's); tcp/0.0.0.0:7447 for other hosts",
    )
    add_zenoh_config_argument(router)
    add_log_level_argument(router, "WARNING")
    router.set_defaults(handler=cmd_router)

    worker = sub.add_parser("worker", help="a grasp worker serving trials until stopped")
    add_worker_arguments(worker)
    worker.set_defaults(handler=cmd_worker)


# --------------------------------------------------------------------- settings
def settings_from(args: argparse.Namespace) -> Any:
    from graspbo_common.objective import objective_space
    from graspbo_common.protocol import ObjectiveSpec
    from graspbo_common.space import ParameterError, ParameterSpace
    from graspbo_optimizer.cli import bo_config_from
    from graspbo_optimizer.service import RunSettings

    args = with_defaults(args)
    if args.run_id is not None:
        valid_id(args.run_id, "--run-id")
    max_trials = DEFAULT_MAX_TRIALS if args.max_trials is None else args.max_trials
    if max_trials < 1:
        raise GraspboError(f"--max-trials must be >= 1, got {max_trials}")
    asset = None
    if args.objective == "grasp":
        if args.space is not None:
            raise GraspboError(
                f"--space {args.space}: the grasp objective's space comes from --object and "
                "--dims; --space is for a synthetic or user objective (--objective)"
            )
        space, objective, asset = _grasp_objective(args)
        label = objective.object
    else:
        # Read here, on the operator's host; the workers get the space itself in each request.
        given = None if args.space is None else ParameterSpace.from_toml(args.space)
        space = objective_space(args.objective, given)
        try:
            objective = ObjectiveSpec(
                args.objective, space=None if given is None else ObjectiveSpec.inline(given)
            )
        except ParameterError as exc:
            raise GraspboError(f"--space {args.space}: {exc}") from None
        label = re.sub(r"[^A-Za-z0-9_-]+", "-", args.objective)
    run_id = args.run_id or default_run_id(label, args.seed)
    bo_config = _with_pose_noise_as_input_noise(args, bo_config_from(args), space)
    return RunSettings(
        run_id=run_id,
        objective=objective,
        space=space,
        strategy=args.strategy,
        seed=args.seed,
        bo_config=bo_config,
        max_trials=max_trials,
        trial_timeout_s=args.trial_timeout,
        max_attempts=args.max_attempts,
        wait_for_workers_s=args.wait_for_workers,
        journal_fsync=not args.no_journal_fsync,
        report_executions=args.report_executions,
        object_asset=asset,
    )


def _grasp_objective(args: argparse.Namespace) -> tuple[Any, Any, bytes | None]:
    """The grasp space and the grasp objective a run's options describe (checked), and the
    asset of a user's mesh (``--object-file``)."""
    from graspbo_common.hands import get_hand
    from graspbo_common.objects import get_object, grasp_space
    from graspbo_common.protocol import ObjectiveSpec, PoseNoiseSpec

    get_hand(args.hand)
    dims: int | list[str] = int(args.dims) if args.dims.isdigit() else args.dims.split(",")
    loaded = load_object_file(args)
    if loaded is None:
        get_object(args.object)
        space = grasp_space(args.object, dims, hand=args.hand)
    else:
        space = grasp_space(loaded.mesh, dims, hand=args.hand)
    noise = PoseNoiseSpec(args.noise_position_m, args.noise_rotation_rad, args.noise_output)
    has_noise = any(
        v > 0 for v in (args.noise_position_m, args.noise_rotation_rad, args.noise_output)
    )
    for v in (args.noise_position_m, args.noise_rotation_rad, args.noise_output):
        if not v >= 0:
            raise GraspboError(f"noise sigmas must be >= 0, got {v}")
    check_dynamic_options(args)
    objective = ObjectiveSpec(
        "grasp",
        object=args.object if loaded is None else loaded.mesh.name,
        object_sha256=None if loaded is None else loaded.mesh.sha256,
        hand=args.hand,
        noise=noise if has_noise else None,
        closure=check_closure(args.closure, args.hand),
        procedure=check_procedure(args.procedure),
        touch_m=check_touch(args.touch_tolerance_m),
        physics=args.physics,
        lift_test=args.lift_test,
        score=args.score,
        object_mass_kg=args.object_mass_kg,
    )
    return space, objective, None if loaded is None else loaded.asset


def _with_pose_noise_as_input_noise(args: argparse.Namespace, bo_config: Any, space: Any) -> Any:
    """UBO's input noise is a grasp run's own pose noise unless --input-noise says otherwise."""
    if args.strategy != "ubo" or bo_config.input_noise is not None or args.objective != "grasp":
        return bo_config
    from graspbo_common.objects import executed_noise_sd

    sd = tuple(
        executed_noise_sd(n, args.noise_position_m, args.noise_rotation_rad) for n in space.names
    )
    return dataclasses.replace(bo_config, input_noise=sd) if any(v > 0 for v in sd) else bo_config


def default_run_id(label: str, seed: int) -> str:
    """``date-time-label-sSEED-random``, the label cut from the left (a function's name is at
    its end) so that the id fits the 64 characters of a key."""
    stamp, tag = time.strftime("%Y%m%d-%H%M%S"), uuid.uuid4().hex[:4]
    room = MAX_RUN_ID - len(f"{stamp}--s{seed}-{tag}")
    label = label[len(label) - room :].lstrip("-_") if len(label) > room else label
    return f"{stamp}-{label}-s{seed}-{tag}"


class ProgressLine:
    """The run's status line on stderr (trials, rate, ETA, best, workers):
    :class:`graspbo_common.progress.ProgressMeter`."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self._meter: Any = None

    def __call__(self, p: Any) -> None:
        if self.quiet:
            return
        if self._meter is None:
            from graspbo_common.progress import ProgressMeter

            self._meter = ProgressMeter(p.max_trials, "run")
        best = "-" if p.best is None else f"{p.best:.5g}"
        self._meter.update(
            p.complete + p.failed,
            f"best {best}  in flight {p.in_flight}  live workers {p.workers}",
        )

    def close(self) -> None:
        if self._meter is not None:
            self._meter.close()


def _print_summary(summary: dict[str, Any], run_dir: Path, as_json: bool) -> None:
    if as_json:
        json.dump({**summary, "run_dir": str(run_dir.resolve())}, sys.stdout)
        sys.stdout.write("\n")
        return
    best = summary["best"]
    c = summary["counts"]
    print(
        f"run {summary['run_id']}: stopped by {summary['stopped_by']} after {c['trials']} "
        f"trials ({c['complete']} complete, {c['failed']} failed, {c['reissued']} re-issued) "
        f"in {summary['seconds']:.1f} s"
    )
    if best is not None:
        params = _readable(best["params"])
        known = known_best(summary)
        beside = "" if known is None else f" (the known best {known[0]:.5g}, {known[1]})"
        print(f"best quality {best['value']:.5g}{beside} at trial {best['trial']}: {params}")
    chosen = summary.get("incumbent")
    if chosen is not None and best is not None and chosen["trial"] != best["trial"]:
        params = _readable(chosen["params"])
        print(
            f"reported grasp (best {chosen['rule'].replace('_', ' ')}) quality "
            f"{chosen['value']:.5g} at trial "
            f"{chosen['trial']}: {params}"
        )
    robust = summary.get("robust")
    if robust:
        print(_robust_line(robust))
    print(f"journal {run_dir / 'trials.jsonl'}, summary {run_dir / 'summary.json'}")


def _readable(params: dict[str, float]) -> str:
    """Grasp parameters as a person reads them: lengths in mm, angles in degrees."""
    out = []
    for name, value in params.items():
        if name.endswith("_m"):
            out.append(f"{name[:-2]} {value * 1e3:.3g} mm")
        elif name.endswith("_rad"):
            out.append(f"{name[:-4]} {math.degrees(value):.3g}°")
        else:
            out.append(f"{name}={value:.5g}")
    return ", ".join(out)


# The ground-truth maps of the default grasper and of the kinematic control.
TRUTH_FOLDERS = ("results/truth", "results/kinematic/truth")


def known_best(summary: dict[str, Any]) -> tuple[float, str] | None:
    """The highest quality of the object's ground-truth map (``graspbo experiment truth``:
    ``TRUTH_FOLDERS``) when the run asks the question that map answers (its object, hand,
    parameters, grasper and closing, noise-free), with where it comes from; else None."""
    import numpy as np

    objective = summary.get("objective") or {}
    best = summary.get("best")
    if objective.get("name") != "grasp" or objective.get("object_sha256") or best is None:
        return None
    root = Path(__file__).resolve().parents[2]
    for folder in TRUTH_FOLDERS:
        path = root / folder / f"{objective['object']}.npz"
        if not path.is_file():
            continue
        with np.load(path) as truth:
            if _truth_matches(truth, objective, best):
                return float(np.nanmax(truth["quality"])), f"{folder}/{path.name}"
    return None


def _truth_matches(truth: Any, objective: dict[str, Any], best: dict[str, Any]) -> bool:
    def recorded(key: str, default: str) -> str:
        return str(truth[key]) if key in truth else default

    return (
        [str(n) for n in truth["names"]] == list(best["params"])
        and recorded("closure", "rigid") == objective.get("closure")
        and recorded("procedure", "place") == objective.get("procedure")
        and float(truth["touch_m"]) == objective.get("touch_m")
        and recorded("hand", "barrett") == objective.get("hand")
        and recorded("physics", "kinematic") == objective.get("physics", "kinematic")
        # The maps are of the quality: a run that scores holding asks another question.
        and objective.get("score", "quality") == "quality"
    )


def _robust_line(robust: dict[str, Any]) -> str:
    """How the chosen grasp fared when executed under pose noise (graspbo_optimizer.robustness)."""
    if "error" in robust:
        return f"robustness of the reported grasp not measured: {robust['error']}"
    noise = (
        f"{robust['executions']} executions with {robust['position_sigma_m'] * 1e3:g} mm / "
        f"{math.degrees(robust['rotation_sigma_rad']):.2g}° pose noise"
    )
    line = (
        f"under {noise}: mean quality {robust['mean']:.4g} (noise-free {robust['noise_free']:.4g}),"
        f" 10th percentile {robust['p10']:.4g}, force closure in "
        f"{100 * robust['force_closure_share']:.0f} %"
    )
    if robust.get("held_share") is not None:
        line += f", held in {100 * robust['held_share']:.0f} %"
    if robust.get("failed_executions"):
        line += (
            f"; {robust['failed_executions']} of the executions did not come to rest (not in "
            "the mean, counted as no force closure)"
        )
    if robust["fragile"]:
        line += (
            "\nWARNING: the reported grasp is fragile: executed with that pose error it "
            "often fails (mean below half its noise-free quality, or force closure in under "
            "80 % of executions); search with --strategy ubo for a grasp that survives it"
        )
    return line


def _journal_failure(service: Any, run_dir: Path, command: str) -> str:
    """One line: what failed, what is safe, and how to go on."""
    c = service.counts
    summary = (
        "summary.json written"
        if service.summary_failure is None
        else f"summary.json not written ({service.summary_failure})"
    )
    recording = "".join(f"; {why}" for why in _recording_failures(service))
    return (
        f"the run stopped: {service.journal_failure}; {c['complete']} trials complete are in "
        f"the journal; {summary}{recording}; free space, then "
        f"`graspbo {command} --resume {run_dir}`"
    )


def _recording_failures(service: Any) -> list[str]:
    return [why for o in service.observers if (why := getattr(o, "failure", None))]


def _serve_until_done(
    service: Any, run_dir: Path, as_json: bool, progress: ProgressLine, command: str = "run"
) -> int:
    previous = {}

    def stop(signum: int, _frame: Any) -> None:
        service.stop_requested.set()

    # A closed terminal (SIGHUP) ends a run as Ctrl-C does: journal closed, summary written.
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        previous[sig] = signal.signal(sig, stop)
    try:
        summary = service.run()
    finally:
        progress.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    _print_summary(summary, run_dir, as_json)
    if service.journal_failure is not None:
        raise GraspboError(_journal_failure(service, run_dir, command))
    if service.summary_failure is not None:
        raise GraspboError(
            f"{run_dir / 'summary.json'} could not be written ({service.summary_failure}); "
            f"the journal {run_dir / 'trials.jsonl'} holds the run"
        )
    for why in _recording_failures(service):
        log.error("%s", why)
    if summary["stopped_by"] == "interrupted":
        return 130
    counts = summary["counts"]
    if counts["failed"] and not counts["complete"]:
        raise GraspboError(
            f"every trial of run {summary['run_id']} failed ({counts['failed']} of them); "
            f"the errors are in {run_dir / 'trials.jsonl'}"
        )
    return 0


# ------------------------------------------------------------------ processes
def start_workers(
    n: int, endpoint: str, run_dir: Path, run_id: str, extra: list[str] | None = None
) -> list[tuple[str, subprocess.Popen[bytes]]]:
    logs = run_dir / "workers"
    try:
        logs.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise GraspboError(f"cannot create {logs}: {exc.strerror or exc}") from None
    procs = []
    for i in range(n):
        # The id's tail: a worker log's name tells which run it served.
        worker_id = f"{run_id[-40:].lstrip('-.')}-w{i}"
        with (logs / f"{worker_id}.log").open("ab") as out:
            proc = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "graspbo_worker.service",
                    "--connect",
                    endpoint,
                    f"--id={worker_id}",  # one "=" argument: an id may start with "-"
                    "--parent-pid",
                    str(os.getpid()),
                    *(extra or []),
                ],
                stdout=out,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
            )
        procs.append((worker_id, proc))
    return procs


def stop_processes(procs: list[tuple[str, subprocess.Popen[bytes]]], grace_s: float = 5.0) -> None:
    for _, proc in procs:
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                proc.terminate()
    deadline = time.monotonic() + grace_s
    for _, proc in procs:
        try:
            proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _watch_workers(
    procs: list[tuple[str, subprocess.Popen[bytes]]], service: Any, run_over: threading.Event
) -> None:
    """Stop the run when every worker process has died (nothing could ever finish it)."""
    while not (service.stop_requested.is_set() or run_over.is_set()):
        if procs and all(p.poll() is not None for _, p in procs):
            log.error("every worker process exited; see the logs in runs/<run-id>/workers/")
            service.worker_failure = True
            service.stop_requested.set()
            return
        run_over.wait(0.5)


def cmd_run(args: argparse.Namespace) -> int:
    import zenoh
    from graspbo_common.zenoh_config import session_config

    logging.basicConfig(level=args.log_level, format="%(asctime)s %(name)s %(message)s")
    if args.workers < 1:
        raise GraspboError(f"--workers must be >= 1, got {args.workers}")
    cores = os.cpu_count() or 1
    if args.workers > cores:
        log.warning(
            "--workers %d is more than the %d cores here: the workers will take turns",
            args.workers,
            cores,
        )
    plan, settings = _plan(args)
    if plan is not None and plan.finished:
        return _leave_finished(plan, args.resume, "run")
    port = args.port or free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    progress = ProgressLine(args.quiet or args.json)
    try:
        session = zenoh.open(session_config("router", listen=[endpoint]))
    except Exception as exc:
        raise GraspboError(f"cannot start the Zenoh router on {endpoint}: {exc}") from None
    procs: list[tuple[str, subprocess.Popen[bytes]]] = []
    processes = ProcessList()
    processes.add(role="router+optimizer", pid=os.getpid(), endpoint=endpoint)
    try:
        service = _open_service(session, args, progress, plan, settings, processes)
        run_dir = service.run_dir
        objective = service.settings.objective.name
        allow = ["--allow", objective] if ":" in objective else []
        procs = start_workers(args.workers, endpoint, run_dir, service.settings.run_id, allow)
        for wid, p in procs:
            processes.add(role="worker", id=wid, pid=p.pid)
        processes.write_to(run_dir / "processes.json")
        # The watcher ends before the workers are stopped, so a normal finish is never
        # mistaken for dying workers, and no thread is left sleeping at interpreter exit.
        run_over = threading.Event()
        watcher = threading.Thread(target=_watch_workers, args=(procs, service, run_over))
        watcher.start()
        try:
            code = _serve_until_done(service, run_dir, args.json, progress)
        finally:
            run_over.set()
            watcher.join()
        if service.worker_failure:
            raise GraspboError(
                f"every worker process exited; see the logs in {run_dir / 'workers'}"
            )
        return code
    finally:
        stop_processes(procs)
        session.close()


def _leave_finished(plan: ResumePlan, run_dir: Path, command: str) -> int:
    """A finished run is left as it is, but for a summary.json that is missing or torn:
    that is rewritten from the journal, and said."""
    if plan.summary_problem is None:
        print(f"graspbo {command}: {plan.finished}", file=sys.stderr)
        return 0
    from graspbo_optimizer.service import OptimizerService

    path = run_dir / "summary.json"
    failure = OptimizerService.rewrite_summary(run_dir)
    if failure is not None:
        raise GraspboError(
            f"{path} {plan.summary_problem} and could not be rewritten ({failure}); the "
            f"journal {run_dir / 'trials.jsonl'} holds the run"
        )
    finished = (plan.finished or "").replace("nothing was changed", "nothing else was changed")
    print(
        f"graspbo {command}: {path} {plan.summary_problem}: rewritten from the journal; {finished}",
        file=sys.stderr,
    )
    return 0


def _plan(args: argparse.Namespace) -> tuple[ResumePlan | None, Any]:
    """Everything checked before a process or a file is started: the resume's plan, or the
    new run's settings."""
    if args.resume is not None:
        if args.out is not None:
            raise GraspboError(
                f"--out {args.out}: a resumed run stays in its own folder ({args.resume}); "
                "leave --out out"
            )
        plan = plan_resume(args)
        _check_record_slice(args, plan.space)
        return plan, None
    settings = settings_from(args)
    _check_record_slice(args, settings.space)
    from graspbo_optimizer.optimizer import Optimizer

    # The optimiser refuses what BOConfig alone cannot tell (UBO without input noise, or
    # with the wrong number of values): refused here, before --out exists.
    Optimizer(settings.space, settings.strategy, settings.seed, settings.bo_config)
    if args.out is None:
        args.out = DEFAULT_RUNS
    check_writable_dir(args.out, "--out")
    return None, settings


def _check_record_slice(args: argparse.Namespace, space: Any) -> None:
    """--record-slice names two of the run's parameters (of a run with more than two)."""
    if args.record_slice is None:
        return
    if args.no_record:
        raise GraspboError("--record-slice picks what the recording draws: drop --no-record or it")
    from graspbo_optimizer.recording import slice_axes

    slice_axes(space, args.record_slice)


def _open_service(
    session: Any,
    args: argparse.Namespace,
    progress: ProgressLine,
    plan: ResumePlan | None,
    settings: Any,
    processes: ProcessList | None = None,
) -> Any:
    """The optimiser service of a new run, or of the run in ``--resume``'s journal."""
    from graspbo_optimizer.service import OptimizerService

    if plan is not None:
        return OptimizerService.resume(
            session,
            args.resume,
            max_trials=args.max_trials,
            overrides=plan.overrides,
            on_progress=progress,
            observers=_recorders(args, args.resume, processes),
        )
    run_dir = args.out / settings.run_id
    service = OptimizerService(
        session,
        settings,
        run_dir,
        on_progress=progress,
        observers=_recorders(args, run_dir, processes),
    )
    service.start_new()
    _write_config(args, run_dir)
    return service


def _write_config(args: argparse.Namespace, run_dir: Path) -> None:
    """``runs/<id>/config.toml``: the run's options, for ``--config`` to repeat the run."""
    from graspbo_common.config_file import config_text
    from graspbo_common.writable import write_atomically

    parser = getattr(args, "parser_of_command", None)
    tokens = getattr(args, "command_line", None)
    if parser is None or tokens is None:
        return  # started from Python, not from the command line
    failure = write_atomically(run_dir / "config.toml", config_text(parser, tokens).encode())
    if failure is not None:
        log.warning("%s could not be written: %s", run_dir / "config.toml", failure)


def cmd_optimizer(args: argparse.Namespace) -> int:
    from graspbo_common.zenoh_config import DEFAULT_ENDPOINT, open_session, session_config

    logging.basicConfig(level=args.log_level, format="%(asctime)s %(name)s %(message)s")
    progress = ProgressLine(args.quiet or args.json)
    plan, settings = _plan(args)
    if plan is not None and plan.finished:
        return _leave_finished(plan, args.resume, "optimizer")
    connect = args.connect or (None if args.zenoh_config else [DEFAULT_ENDPOINT])
    config = session_config("client", connect, config_file=args.zenoh_config)
    with open_session(config, "client") as session:
        service = _open_service(session, args, progress, plan, settings)
        return _serve_until_done(service, service.run_dir, args.json, progress, "optimizer")


def cmd_router(args: argparse.Namespace) -> int:
    from graspbo_common.zenoh_config import (
        DEFAULT_ENDPOINT,
        endpoints_of,
        open_session,
        session_config,
    )

    logging.basicConfig(level=args.log_level, format="%(asctime)s %(name)s %(message)s")
    listen = args.listen or (None if args.zenoh_config else [DEFAULT_ENDPOINT])
    config = session_config("router", listen=listen, config_file=args.zenoh_config)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    session = open_session(config, "router")
    print(f"graspbo router listening on {', '.join(endpoints_of(config, 'router'))}", flush=True)
    try:
        stop.wait()
    finally:
        session.close()
    return 0


def cmd_worker(args: argparse.Namespace) -> int:
    from graspbo_worker.service import run

    return run(args)
