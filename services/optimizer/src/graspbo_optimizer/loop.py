"""The sequential trial loop in one process: ask, evaluate, tell, until the stop rule."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from graspbo_common.objective import Objective

from graspbo_optimizer.optimizer import Optimizer, TrialRecord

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
            "seconds": self.seconds,
            "hyperparameters": optimizer.hyperparameters.to_dict(),
            "trials": [t.to_dict() for t in self.trials],
        }


def run_sequential(
    objective: Objective,
    optimizer: Optimizer,
    max_trials: int,
    on_trial: Callable[[TrialRecord], None] | None = None,
) -> RunResult:
    """Run trials one at a time. An objective that raises or returns a non-finite value
    gives a failed trial; the run goes on and keeps everything evaluated so far."""
    started = time.perf_counter()
    while (reason := optimizer.stop_reason(max_trials)) is None:
        trial = optimizer.ask()
        try:
            value = objective.function(trial.params)
        except Exception as exc:
            record = optimizer.tell_failed(
                trial.trial, f"objective raised {type(exc).__name__}: {exc}"
            )
        else:
            record = optimizer.tell(trial.trial, value)
        if on_trial is not None:
            on_trial(record)
    return RunResult(
        stopped_by=reason,
        trials=optimizer.trials,
        best=optimizer.best,
        seconds=time.perf_counter() - started,
    )
