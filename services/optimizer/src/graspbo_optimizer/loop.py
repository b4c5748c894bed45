"""The sequential trial loop in one process: ask, evaluate, tell, until the stop rule."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from graspbo_common.objective import Objective
from graspbo_common.objective_types import ObjectiveError, objective_outcome

from graspbo_optimizer.optimizer import Optimizer, Trial, TrialRecord

# After its deadline an objective gets this long to give way to the interruption; one that
# swallows it, or waits in C code that never returns to Python, then ends the process.
STUCK_GRACE_S = 10.0

__all__ = ["RunResult", "run_sequential"]


@dataclass(frozen=True)
class RunResult:
    stopped_by: str
    trials: list[TrialRecord]
    best: TrialRecord | None
    seconds: float

    def to_dict(self, optimizer: Optimizer, objective: Objective) -> dict[str, Any]:
        best = self.best
        return {
            "objective": objective.name,
            "strategy": optimizer.strategy,
            "seed": optimizer.seed,
            "stopped_by": self.stopped_by,
            "stop_detail": optimizer.stop_detail,
            "degenerate_fits": optimizer.degenerate_fits,
            "best": None if best is None else best.as_best(),
            "incumbent": optimizer.reported(),
            "known_optimum": objective.optimum,
            "n_trials": len(self.trials),
            "n_failed": sum(t.state == "failed" for t in self.trials),
            "n_infeasible": sum(not t.feasible for t in self.trials),
            "seconds": self.seconds,
            "hyperparameters": optimizer.hyperparameters.to_dict(),
            "trials": [t.to_dict() for t in self.trials],
        }


def run_sequential(
    objective: Objective,
    optimizer: Optimizer,
    max_trials: int,
    on_trial: Callable[[TrialRecord], None] | None = None,
    trial_timeout_s: float | None = None,
) -> RunResult:
    """Run trials one at a time. An objective that raises (SystemExit too; not
    KeyboardInterrupt, which stops the run), returns something other than a
    finite number, or does not return within ``trial_timeout_s`` gives a failed trial; the
    run goes on and keeps everything evaluated so far."""
    started = time.perf_counter()
    while (reason := optimizer.stop_reason(max_trials)) is None:
        trial = optimizer.ask()
        record = _evaluate(objective, optimizer, trial, trial_timeout_s)
        if on_trial is not None:
            on_trial(record)
    return RunResult(
        stopped_by=reason,
        trials=optimizer.trials,
        best=optimizer.best,
        seconds=time.perf_counter() - started,
    )


class TrialTimeout(BaseException):
    """Raised inside an objective at its deadline. Not an Exception: an objective's own
    ``except Exception`` must not swallow it and carry on."""


def _evaluate(
    objective: Objective, optimizer: Optimizer, trial: Trial, timeout_s: float | None
) -> TrialRecord:
    # A copy: an objective that changes the dict it is given must not move the point the
    # optimiser records for the trial.
    params = dict(trial.params)
    try:
        with _deadline(timeout_s):
            value = objective.function(params)
    except TrialTimeout:
        return optimizer.tell_failed(
            trial.trial, f"objective did not return within {timeout_s:g} s (--trial-timeout)"
        )
    # SystemExit is a BaseException: an objective's sys.exit() would otherwise end the run
    # with nothing printed. KeyboardInterrupt stays out: Ctrl-C must still stop the run.
    except (Exception, SystemExit) as exc:
        return optimizer.tell_failed(trial.trial, _raised(exc))
    try:
        outcome = objective_outcome(value)
    except ObjectiveError as exc:
        return optimizer.tell_failed(trial.trial, str(exc))
    return optimizer.tell(trial.trial, outcome.value, outcome.feasible)


def _raised(exc: BaseException) -> str:
    """``objective raised ValueError: why``, or only the name when there is no why."""
    why = str(exc)
    return f"objective raised {type(exc).__name__}" + (f": {why}" if why else "")


@contextlib.contextmanager
def _deadline(timeout_s: float | None) -> Iterator[None]:
    """Interrupt the body with :class:`TrialTimeout` after ``timeout_s`` (SIGALRM: the main
    thread only, where ``graspbo optimize`` calls its objective)."""
    if timeout_s is None or threading.current_thread() is not threading.main_thread():
        yield
        return

    def expire(_signum: int, _frame: Any) -> None:
        raise TrialTimeout

    previous = signal.signal(signal.SIGALRM, expire)
    returned = threading.Event()
    watchdog = threading.Thread(
        target=_end_if_stuck, args=(returned, timeout_s + STUCK_GRACE_S), daemon=True
    )
    signal.setitimer(signal.ITIMER_REAL, timeout_s)
    watchdog.start()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        returned.set()


def _end_if_stuck(returned: threading.Event, after_s: float) -> None:
    if not returned.wait(after_s):
        sys.stderr.write(
            f"graspbo optimize: error: the objective did not return within {after_s:g} s and "
            "could not be interrupted (it ignores signals); the trials before it are lost\n"
        )
        sys.stderr.flush()
        os._exit(2)
