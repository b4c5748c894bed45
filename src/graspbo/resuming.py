"""What a ``--resume`` command line may say: it must not redefine the run, it may change how
the run is carried out, and a finished run is left alone unless more trials are asked for.

The options that define a run have no default on the command line of ``run`` and
``optimizer`` (``None`` means "not given"; :func:`with_defaults` fills in the defaults of a
new run), so a resume can tell ``--seed 0`` from no ``--seed`` at all.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from graspbo_common.errors import GraspboError
from graspbo_common.grasping import (
    DEFAULT_CLOSURE,
    DEFAULT_PHYSICS,
    DEFAULT_PROCEDURE,
    DEFAULT_SCORE,
    DEFAULT_TOUCH_M,
)
from graspbo_common.hands import DEFAULT_HAND

__all__ = ["DEFINING", "OPERATIONAL", "ResumePlan", "plan_resume", "with_defaults"]

# dest -> default of a new run: what the run is (refused if it differs on a resume).
DEFINING: dict[str, Any] = {
    "objective": "grasp",
    "object": "mug",
    "hand": DEFAULT_HAND,
    "dims": "2",
    "strategy": "bo",
    "seed": 0,
    "noise_position_m": 0.0,
    "noise_rotation_rad": 0.0,
    "noise_output": 0.0,
    "closure": DEFAULT_CLOSURE,
    "procedure": DEFAULT_PROCEDURE,
    "touch_tolerance_m": DEFAULT_TOUCH_M,
    "physics": DEFAULT_PHYSICS,
    "lift_test": False,
    "score": DEFAULT_SCORE,
    "object_mass_kg": None,
}
# dest -> (RunSettings field, default of a new run): how the run is carried out; a resume
# that gives one applies it from then on.
OPERATIONAL: dict[str, tuple[str, Any]] = {
    "trial_timeout": ("trial_timeout_s", 60.0),
    "max_attempts": ("max_attempts", 3),
    "report_executions": ("report_executions", 32),
    "wait_for_workers": ("wait_for_workers_s", 120.0),
}


def with_defaults(args: argparse.Namespace) -> argparse.Namespace:
    """``args`` with every option that was not given set to a new run's default."""
    values = vars(args).copy()
    for dest, default in DEFINING.items():
        if values.get(dest) is None:
            values[dest] = default
    for dest, (_, default) in OPERATIONAL.items():
        if values.get(dest) is None:
            values[dest] = default
    return argparse.Namespace(**values)


@dataclass
class ResumePlan:
    """``finished``: why there is nothing to do; else the settings a resume changes;
    ``space``: the run's parameter space (from its journal)."""

    finished: str | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    space: Any = None
    # Of a finished run: what is wrong with its summary.json (None: it is whole), so that
    # the resume rewrites it from the journal; a process killed between the journal's
    # stopped record and the summary leaves none.
    summary_problem: str | None = None


def _flag(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def _same(a: Any, b: Any) -> bool:
    """Equal as they would be stored in the journal (a tuple there reads back as a list)."""
    return json.dumps(a, default=list) == json.dumps(b, default=list)


def _conflicts(args: argparse.Namespace, run: Any) -> list[str]:
    from graspbo_optimizer.cli import bo_changes

    o = run.objective
    noise = o.noise
    has: dict[str, Any] = {
        "objective": o.name,
        "object": o.object,
        "hand": o.hand,
        "strategy": run.strategy,
        "seed": run.seed,
        "noise_position_m": noise.position_sigma_m if noise else 0.0,
        "noise_rotation_rad": noise.rotation_sigma_rad if noise else 0.0,
        "noise_output": noise.output_sigma if noise else 0.0,
        "closure": o.closure,
        "procedure": o.procedure,
        "touch_tolerance_m": o.touch_m,
        "physics": o.physics,
        "lift_test": o.lift_test,
        "score": o.score,
        "object_mass_kg": o.object_mass_kg,
    }
    out = [
        f"{_flag(dest)} {getattr(args, dest)} (the run's: {had})"
        for dest, had in has.items()
        if getattr(args, dest) is not None and not _same(getattr(args, dest), had)
    ]
    if args.space is not None:
        from graspbo_common.protocol import ObjectiveSpec
        from graspbo_common.space import ParameterSpace

        # The run's record holds the space, not the file's name: the file must say the same.
        given = ParameterSpace.from_toml(args.space)
        if ObjectiveSpec.inline(given) != ObjectiveSpec.inline(run.space):
            had = ", ".join(f"{p.name} [{p.low:g}, {p.high:g}]" for p in run.space.parameters)
            out.append(f"--space {args.space} (a different space; the run's: {had})")
    if args.dims is not None:
        names = ",".join(run.space.names)
        if o.name != "grasp":
            out.append(f"--dims {args.dims} (the run's objective {o.name} has no --dims)")
        else:
            from graspbo_common.objects import PARAMETER_NAMES, grasp_space

            dims: int | list[str] = int(args.dims) if args.dims.isdigit() else args.dims.split(",")
            if o.object_sha256 is not None:  # a user's mesh: its names are the run's question
                asked = tuple(PARAMETER_NAMES[:dims]) if isinstance(dims, int) else tuple(dims)
            else:
                asked = grasp_space(o.object or "mug", dims, hand=o.hand).names
            if asked != run.space.names:
                out.append(f"--dims {args.dims} (the run's: {names})")
    for key, value in bo_changes(args).items():
        had = getattr(run.bo_config, key)
        if not _same(value, had):
            out.append(f"optimiser setting {key}={value} (the run's: {had})")
    return out


def plan_resume(args: argparse.Namespace) -> ResumePlan:
    """Check a ``--resume`` command line against the run's journal (read, not changed)."""
    from graspbo_optimizer.journal import read_journal, replay
    from graspbo_optimizer.run_lock import RunLock
    from graspbo_optimizer.service import settings_of_header

    run_dir: Path = args.resume
    if args.max_trials is not None and args.max_trials < 1:
        raise GraspboError(f"--max-trials must be >= 1, got {args.max_trials}")
    if args.run_id is not None:
        raise GraspboError("--run-id names a new run: --resume continues the run in RUN_DIR")
    if args.object_file is not None:
        raise GraspboError(
            "--object-file names a new run's object: --resume serves the run's own "
            "(RUN_DIR/object.obj)"
        )
    if not run_dir.is_dir():
        raise GraspboError(f"--resume {run_dir}: no such run directory (expected runs/<run-id>)")
    path = run_dir / "trials.jsonl"
    if not path.is_file():
        # Before the lock: taking it would leave a lock file in a folder that is not a run.
        raise GraspboError(
            f"--resume {run_dir}: not a run (it has no trials.jsonl): expected runs/<run-id>"
        )
    # Refused before a router or a worker is started; the service takes the lock for good.
    RunLock(run_dir).release()
    header, trials, stopped = replay(read_journal(path))
    run = settings_of_header(header, path)
    if args.max_trials is not None and args.max_trials < len(trials):
        raise GraspboError(
            f"argument --max-trials: the run has {len(trials)} trials already: expected "
            f"N >= {len(trials)} (a budget is the total, not the trials to add)"
        )
    conflicts = _conflicts(args, run)
    if conflicts:
        raise GraspboError(
            f"--resume {run_dir}: the command line conflicts with the run's settings: "
            f"{'; '.join(conflicts)}; drop them to resume the run as it was started"
        )
    done = sum(h.state != "issued" for h in trials.values())
    wants_more = args.max_trials is not None and args.max_trials > done
    if stopped is not None and not wants_more:
        return ResumePlan(
            finished=f"run {run.run_id} is finished (stopped by {stopped} after {done} trials); "
            f"nothing was changed: ask for more with --max-trials N (N > {done})",
            space=run.space,
            summary_problem=_summary_problem(run_dir / "summary.json", run.run_id),
        )
    overrides = {
        setting: getattr(args, dest)
        for dest, (setting, _) in OPERATIONAL.items()
        if getattr(args, dest) is not None
    }
    if args.no_journal_fsync:
        overrides["journal_fsync"] = False
    return ResumePlan(overrides=overrides, space=run.space)


def _summary_problem(path: Path, run_id: str) -> str | None:
    """Why ``path`` is not the summary of run ``run_id``, or None if it is."""
    try:
        data = json.loads(path.read_bytes())
    except FileNotFoundError:
        return "was missing"
    except OSError as exc:
        return f"could not be read ({exc.strerror or exc})"
    except ValueError:
        return "was torn (not JSON)"
    if not isinstance(data, dict) or data.get("run_id") != run_id:
        return "was not this run's summary"
    return None
